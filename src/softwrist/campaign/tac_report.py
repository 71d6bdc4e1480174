"""The TAC section of a campaign report: one row per cell of every TAC study.

A cell is a plant, a design and one value of every parameter the study varies (a grid point
and sample point: one user on one wrist); its trials give the completion rate (completed
trials over the cell's trials written so far, errors counted as not completed), the median
completion time [s], path efficiency [-] and overshoot [% of the distance] of the completed
trials (:func:`~softwrist.simulation.user.tac.summarise`'s measures) and the diverged trials.
"""

from __future__ import annotations

import math
import statistics
from typing import Any

from softwrist.campaign.spec import CampaignSpec, StudySpec

__all__ = ["tac_tables"]

Row = dict[str, Any]


def _median(xs: list[Any]) -> str:
    ok = [float(x) for x in xs if x is not None and math.isfinite(float(x))]
    return f"{statistics.median(ok):.3g}" if ok else "-"


def _value(v: Any) -> str:
    if v is None:
        return "-"
    return ("yes" if v else "no") if isinstance(v, bool) else f"{v:.4g}"


def _study_table(rows: list[Row], study: StudySpec) -> list[str]:
    names = list(study.parameters)
    cells: dict[tuple[Any, ...], list[Row]] = {}
    for r in sorted((r for r in rows if r["study"] == study.name), key=lambda r: r["index"]):
        key = (r["plant"], r["design"], *(r.get(f"param_{k}") for k in names))
        cells.setdefault(key, []).append(r)
    if not cells:
        return []
    head = ["plant", "design", *names, "trials", "completed", "median time [s]",
            "median path efficiency", "median overshoot [%]", "diverged"]  # fmt: skip
    out = [f"Study {study.name}: {len(cells)} cells of {study.tac.trials if study.tac else 0} "
           "trials (median of the completed trials):", "", "| " + " | ".join(head) + " |",
           "|" + "---|" * len(head)]  # fmt: skip
    for key, mine in cells.items():
        done = [r for r in mine if r["status"] == "ok" and r["tac_completed"]]
        rate = 100.0 * len(done) / len(mine)
        medians = [_median([r[c] for r in done])
                   for c in ("tac_time_s", "tac_path_efficiency", "tac_overshoot_pct")]  # fmt: skip
        diverged = sum(bool(r["diverged"]) for r in mine)
        line = [*map(str, key[:2]), *map(_value, key[2:]), str(len(mine)), f"{rate:.0f} %",
                *medians, str(diverged)]  # fmt: skip
        out.append("| " + " | ".join(line) + " |")
    return [*out, ""]


def tac_tables(rows: list[Row], spec: CampaignSpec) -> list[str]:
    """The Markdown lines of every TAC study's table of cells (module docstring)."""
    out: list[str] = []
    for study in spec.studies:
        if study.tac is not None:
            out += _study_table(rows, study)
    return out
