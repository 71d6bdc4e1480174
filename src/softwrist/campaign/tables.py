"""The grid tables of a campaign report: one row per grid point, one column per design.

For every study sampled on a grid alone (no distributions), and every motion of it, a Markdown
table whose cells are what that motion measures:

* a point-to-point move: RMSE [rad] / final (steady-state) error [rad] / 2 % settling time [s],
  or ``div (x)`` when the run diverged, its RMSE exceeds :data:`DIVERGED_RMSE_RAD` or it never
  settled (x its RMSE [rad]);
* the tip pulse: the recovery time [s] and the peak error after the pulse [rad];
* the circle: the tip-direction RMSE after the spin-up [deg].

The shipped ``mismatch`` spec's first table is the README's mismatch table.
"""

from __future__ import annotations

import math
from typing import Any

from softwrist.campaign.spec import CampaignSpec, StudySpec

__all__ = ["DIVERGED_RMSE_RAD", "grid_tables", "move_cell"]

#: RMSE above which a point-to-point move counts as diverged in the tables [rad].
DIVERGED_RMSE_RAD = 0.1

Row = dict[str, Any]


def move_cell(r: Row) -> str:
    """The cell of a point-to-point move (module docstring)."""
    rmse, settle = r["rmse_rad"], r["settling_time_s"]
    if r["status"] != "ok":
        return "error"
    if rmse is None or not math.isfinite(rmse):
        return "div"
    if r["diverged"] or rmse > DIVERGED_RMSE_RAD or settle is None:
        return f"div ({rmse:.2g})"
    return f"{rmse:.2e} / {r['steady_state_error_rad']:.1e} / {settle:.2f}"


def _cell(r: Row, motion: Any) -> str:
    if r["status"] != "ok":
        return "error"
    if motion.circle:
        deg = r["tip_direction_rmse_deg"]
        return "-" if deg is None else f"tip-direction RMSE {deg:.2f} deg"
    if motion.disturbance:
        rec, peak = r["recovery_time_s"], r["peak_error_after_disturbance_rad"]
        rec_text = "none" if rec is None else f"{round(rec, 3)} s"
        return f"recovery {rec_text}, peak error {peak:.3f} rad"
    return move_cell(r)


def _value(v: Any) -> str:
    return ("yes" if v else "no") if isinstance(v, bool) else f"{v:g}"


def _study_tables(rows: list[Row], study: StudySpec) -> list[str]:
    names = [k for k, _ in study.grid]
    mine = sorted((r for r in rows if r["study"] == study.name), key=lambda r: r["index"])
    out: list[str] = []
    for motion in study.motions:
        cells: dict[tuple[Any, ...], dict[str, str]] = {}
        for r in mine:
            if r["motion"] == motion.name:
                key = tuple(r[f"param_{k}"] for k in names)
                cells.setdefault(key, {})[r["design"]] = _cell(r, motion)
        if not cells:
            continue
        out += [f"Study {study.name}, motion {motion.name} ({len(cells)} grid points):", "",
                "| " + " | ".join([*names, *study.designs]) + " |",
                "|" + "---|" * (len(names) + len(study.designs))]  # fmt: skip
        for key in cells:  # in the order of the runs: the grid's first parameter slowest
            row = [*map(_value, key), *(cells[key].get(d, "-") for d in study.designs)]
            out.append("| " + " | ".join(row) + " |")
        out.append("")
    return out


def grid_tables(rows: list[Row], spec: CampaignSpec) -> list[str]:
    """The Markdown lines of every grid study's tables (module docstring)."""
    out: list[str] = []
    for study in spec.studies:
        if study.tac is None and study.grid and not study.distributions:
            out += _study_tables(rows, study)
    return out
