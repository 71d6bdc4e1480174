"""The report of a campaign folder: ``DIR/report.md`` and its figures in ``DIR/report/``.

* the divergence (and error) rate of each design, as a table and a bar chart;
* the distribution of each metric per design (box plots, one figure per metric);
* the worst runs (errors and diverged runs first, then by RMSE) with their parameters and the
  one command that reruns each (``softwrist campaign SPEC --only RUN_ID``); every text of a
  command (the spec's source from ``campaign.json``, the run ids from the part files: both
  come from the folder, which anyone may have written) is quoted with :func:`shlex.quote`, and
  the rerun folder's name keeps only letters, digits, ``_`` and ``-``;
* which parameters drive the tracking error: Sobol indices (first order S1 and total ST, SALib)
  for studies sampled with ``method = "saltelli"``, Spearman rank correlations of each varied
  parameter with the RMSE otherwise (a diverged run ranks as the worst);
* the grid tables of the studies sampled on a grid alone (:mod:`~softwrist.campaign.tables`);
* a TAC study's completion rate and median completion time per cell
  (:mod:`~softwrist.campaign.tac_report`).
"""

from __future__ import annotations

import json
import math
import re
import shlex
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from softwrist.campaign.results import read_results
from softwrist.campaign.spec import CampaignSpec, load_spec
from softwrist.campaign.tables import grid_tables
from softwrist.campaign.tac_report import tac_tables
from softwrist.errors import ConfigError

__all__ = ["METRICS_SHOWN", "rerun_command", "write_report"]

#: Metrics plotted per design (those with no value in any run are left out).
METRICS_SHOWN = (
    "rmse_rad", "steady_state_error_rad", "settling_time_s", "peak_error_rad",
    "recovery_time_s", "peak_error_after_disturbance_rad", "tip_direction_rmse_deg",
    "peak_tension_N",
)  # fmt: skip
WORST = 10

Row = dict[str, Any]


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)


_SAFE = re.compile(r"[A-Za-z0-9_-]+")


def _md(text: object, code: bool = False) -> str:
    """A text as one Markdown table cell (a code span if ``code`` and it is a plain word),
    escaped so that it cannot end the cell or the row."""
    t = str(text)
    if code and _SAFE.fullmatch(t):
        return f"`{t}`"
    return " ".join(t.split()).replace("\\", "\\\\").replace("|", "\\|").replace("`", "\\`")


def rerun_command(source: str, run_id: str) -> str:
    """The shell command that reruns ``run_id`` of the spec ``source`` into ``rerun/ID``, every
    argument quoted (:func:`shlex.join`; ``shlex.split`` gives back the argv) and the id joined
    to its option (``--only=ID``: an id that starts with ``-`` stays the option's value)."""
    folder = "rerun/" + ("".join(c if _SAFE.fullmatch(c) else "_" for c in run_id) or "_")
    return shlex.join(["softwrist", "campaign", source, f"--only={run_id}", "--out", folder])


def _source(folder: Path) -> str | None:
    """The spec's source recorded in ``campaign.json`` (None: no such file or no string)."""
    try:
        meta = json.loads((folder / "campaign.json").read_text())
    except (OSError, ValueError):
        return None
    source = meta.get("source") if isinstance(meta, dict) else None
    return source if isinstance(source, str) else None


def _spec(folder: Path) -> CampaignSpec | None:
    for candidate in (_source(folder), folder / "spec.toml"):
        if candidate:
            try:
                return load_spec(candidate)
            except ConfigError:
                continue
    return None


def _divergence(rows: list[Row], designs: list[str], figs: Path) -> list[str]:
    from matplotlib.figure import Figure

    lines = ["| design | runs | diverged | rate | errors |", "|---|---|---|---|---|"]
    rates = []
    for d in designs:
        mine = [r for r in rows if r["design"] == d]
        div = sum(bool(r["diverged"]) for r in mine)
        err = sum(r["status"] != "ok" for r in mine)
        rates.append(div / len(mine))
        lines.append(f"| {d} | {len(mine)} | {div} | {100 * div / len(mine):.1f} % | {err} |")
    fig = Figure(figsize=(6, 3), layout="constrained")
    ax = fig.add_subplot()
    ax.bar(designs, [100 * r for r in rates], color="tab:red")
    ax.set_ylabel("diverged runs [%]")
    ax.set_ylim(0, 100)
    ax.tick_params(axis="x", labelrotation=20)
    fig.savefig(figs / "divergence.png", dpi=110)
    return [*lines, "", "![divergence rate per design](report/divergence.png)", ""]


def _boxplots(rows: list[Row], designs: list[str], figs: Path) -> list[str]:
    from matplotlib.figure import Figure

    out = ["| metric | design | n | median | p95 | max |", "|---|---|---|---|---|---|"]
    images = []
    for metric in METRICS_SHOWN:
        data = [np.array([r[metric] for r in rows if r["design"] == d and r[metric] is not None],
                         dtype=float) for d in designs]  # fmt: skip
        if not any(x.size for x in data):
            continue
        for d, x in zip(designs, data, strict=True):
            if x.size:
                p = np.percentile(x, [50, 95, 100])
                out.append(f"| {metric} | {d} | {x.size} | {p[0]:.3g} | {p[1]:.3g} | {p[2]:.3g} |")
        fig = Figure(figsize=(7, 3.5), layout="constrained")
        ax = fig.add_subplot()
        ax.boxplot([x if x.size else [math.nan] for x in data], tick_labels=designs)
        positive = all(np.all(x > 0) for x in data if x.size)
        if positive and max(x.max() for x in data if x.size) > 50 * min(
            x.min() for x in data if x.size
        ):
            ax.set_yscale("log")
        ax.set_ylabel(metric)
        ax.tick_params(axis="x", labelrotation=20)
        fig.savefig(figs / f"{metric}.png", dpi=110)
        images.append(f"![{metric} per design](report/{metric}.png)")
    return [*out, "", *images, ""]


def _badness(r: Row) -> tuple[int, float]:
    rmse = r["rmse_rad"]
    return (2 if r["status"] != "ok" else 1 if r["diverged"] else 0,
            math.inf if rmse is None else float(rmse))  # fmt: skip


def _worst(rows: list[Row], params: list[str], source: str) -> list[str]:
    worst = sorted(rows, key=_badness, reverse=True)[:WORST]
    head = "| run | design | motion | " + " | ".join(params) + " | RMSE [rad] | status |"
    lines = [head, "|" + "---|" * (5 + len(params))]
    cmds = []
    for r in worst:
        status = r["status"] if r["status"] != "ok" else "diverged" if r["diverged"] else "ok"
        cells = " | ".join(_fmt(r.get(f"param_{p}")) for p in params)
        lines.append(f"| {_md(r['run_id'], code=True)} | {_md(r['design'])} | {_md(r['motion'])} | "
                     f"{cells} | {_fmt(r['rmse_rad'])} | {_md(status)} |")  # fmt: skip
        cmds.append(rerun_command(source, r["run_id"]))
    return [*lines, "", "Rerun one (trajectory, metrics and figures):", "", "```",
            *cmds, "```", ""]  # fmt: skip


def _error_score(r: Row) -> float:
    """RMSE with a diverged or failed run as the worst (+inf, for ranks)."""
    if r["status"] != "ok" or r["diverged"] or r["rmse_rad"] is None:
        return math.inf
    return float(r["rmse_rad"])


def _rank_correlations(rows: list[Row], designs: list[str], params: list[str]) -> list[str]:
    varied = [p for p in params if len({r.get(f"param_{p}") for r in rows}) > 1]
    if not varied:
        return ["No parameter varies.", ""]
    lines = ["Spearman rank correlation of each parameter with the RMSE (diverged runs rank "
             "worst), per design:", "", "| design | " + " | ".join(varied) + " |",
             "|" + "---|" * (1 + len(varied))]  # fmt: skip
    for d in designs:
        mine = [r for r in rows if r["design"] == d]
        y = np.array([_error_score(r) for r in mine])
        cells = []
        for p in varied:
            x = np.array([float(r.get(f"param_{p}") or 0.0) for r in mine])
            if np.ptp(x) == 0 or np.ptp(stats.rankdata(y)) == 0:
                cells.append("-")
                continue
            rho = stats.spearmanr(x, y).statistic
            cells.append(f"{rho:+.2f}")
        lines.append(f"| {d} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def _sobol_indices(rows: list[Row], spec: CampaignSpec) -> list[str]:
    from SALib.analyze import sobol

    lines = []
    for study in spec.studies:
        if study.method != "saltelli" or not study.distributions:
            continue
        names = [k for k, _ in study.distributions]
        groups: dict[tuple, dict[int, float]] = defaultdict(dict)
        for r in rows:
            if r["study"] == study.name:
                key = (r["design"], r["motion"], *(r.get(f"param_{g}") for g, _ in study.grid))
                groups[key][int(r["sample"])] = _error_score(r)
        lines += [f"Sobol indices of the RMSE, study {study.name} (first order S1 / total ST):",
                  "", "| design | motion | grid | " + " | ".join(names) + " |",
                  "|" + "---|" * (3 + len(names))]  # fmt: skip
        for key, ys in groups.items():
            if len(ys) != study.n_samples:
                continue  # an incomplete group (campaign still running)
            y = np.array([ys[j] for j in range(study.n_samples)])
            y = np.where(np.isfinite(y), y, np.nanmax(np.where(np.isfinite(y), y, np.nan)) * 10)
            problem = {"num_vars": len(names), "names": names, "bounds": [[0, 1]] * len(names)}
            s = sobol.analyze(problem, y, calc_second_order=False, print_to_console=False)
            cells = " | ".join(f"{a:.2f} / {b:.2f}" for a, b in zip(s["S1"], s["ST"], strict=True))
            lines.append(
                f"| {key[0]} | {key[1]} | {', '.join(map(_fmt, key[2:])) or '-'} | {cells} |"
            )
        lines.append("")
    return lines


def write_report(folder: Path) -> Path:
    """Write ``folder/report.md`` and ``folder/report/*.png``; returns the report's path."""
    if not folder.is_dir():
        raise ConfigError(f"{folder}: no such campaign folder")
    rows = read_results(folder / "runs").to_pylist()
    spec = _spec(folder)
    figs = folder / "report"
    figs.mkdir(exist_ok=True)
    designs = list(dict.fromkeys(r["design"] for r in rows))
    params = [c.removeprefix("param_") for c in rows[0] if c.startswith("param_")]
    name = spec.name if spec else folder.name
    total = spec.n_runs if spec else len(rows)
    source = spec.source if spec and spec.source else str(folder / "spec.toml")
    md = [f"# Campaign {name}", "",
          f"{len(rows)} of {total} runs finished ({len(designs)} designs); "
          f"{rows[0]['versions']}.", "", "## Divergence per design", "",
          *_divergence(rows, designs, figs), "## Metrics per design", "",
          *_boxplots(rows, designs, figs), "## Worst runs", "", *_worst(rows, params, source),
          "## What drives the error", "", *_rank_correlations(rows, designs, params)]  # fmt: skip
    if spec is not None:
        md += _sobol_indices(rows, spec)
        tables = grid_tables(rows, spec)
        if tables:
            md += ["## Grid tables", "", *tables]
        tac = tac_tables(rows, spec)
        if tac:
            md += ["## TAC cells", "", *tac]
    path = folder / "report.md"
    path.write_text("\n".join(md) + "\n")
    return path
