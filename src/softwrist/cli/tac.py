"""``softwrist tac``: the Target Achievement Control test with a simulated myoelectric user.

Each design runs the same trials (targets in the 2-D bending space at a few distances and
sizes, a dwell, a timeout) on the rig preset with the hand, on the CC plant or the MuJoCo
twin, spread over ``--workers`` processes. Per design it
prints and writes the completion rate, the median completion time, path efficiency and
overshoot and the diverged count (DIR/summary.json), every trial (DIR/trials.csv) and, unless
``--no-plots``, each design's paths in the bending plane and a bar chart (docs/user.md).
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from softwrist.cli.extras import DESIGN_EXTRAS, require_extra
from softwrist.cli.holdable import DegreeGrid
from softwrist.cli.options import SEED, Number, add_wrist_option, check_output_dir
from softwrist.cli.progress import Progress
from softwrist.cli.twin import add_twin_options, twin_settings
from softwrist.errors import ConfigError
from softwrist.export.safe_files import refuse_symlinks, write_text_atomic
from softwrist.io.config import load_wrist
from softwrist.io.logs import jsonable
from softwrist.io.user_config import load_user
from softwrist.provenance import provenance
from softwrist.simulation.controllers import CONTROLLERS
from softwrist.simulation.study import with_payload
from softwrist.simulation.user import UserSettings, fast_user
from softwrist.simulation.user.tac import TacOutcome, TacSummary, TacTask, summarise, tac_trials

__all__ = ["ALL_DESIGNS", "register", "run"]

#: ``--design all``: the default design, the paper's and the baselines.
ALL_DESIGNS = ("robust", "paper", "pi-travel", "computed-torque", "sliding-mode", "mrac", "nmpc")
#: The per-trial columns of DIR/trials.csv.
COLUMNS = ("design", "plant", "trial", "target_ux_rad", "target_uy_rad", "tolerance_rad",
           "completed", "diverged", "time_s", "path_efficiency", "overshoot_pct",
           "max_lag_rad", "ringing_rad", "cpu_time_s")  # fmt: skip


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``tac`` subcommand."""
    p = sub.add_parser(
        "tac",
        help="the Target Achievement Control test with a simulated myoelectric user",
        description=__doc__.split("\n\n", 1)[1],
    )
    p.add_argument("--design", action="append", default=[], metavar="NAME",
                   help=f"a design (repeatable), or all ({', '.join(ALL_DESIGNS)}); names: "
                   f"{', '.join(CONTROLLERS)} (default: robust)")  # fmt: skip
    p.add_argument("--plant", choices=["cc", "twin"], default="cc",
                   help="the simulated physics: cc (constant curvature) or twin (MuJoCo; "
                   "--twin, --twin-set)")  # fmt: skip
    add_twin_options(p)
    add_wrist_option(p, "plant and model; the 0.4 kg hand is put on")
    p.add_argument("--user", default="default", metavar="default|fast|USER.toml",
                   help="the simulated user: default, fast (no smoothing or delay, twice the "
                   "gain) or a TOML file of UserSettings fields with [emg] and [decoder] "
                   "tables (docs/user.md)")  # fmt: skip
    p.add_argument(
        "--trials", type=Number(int, 1, 10_000), default=12, metavar="N", help="trials per design"
    )
    p.add_argument("--seed", type=SEED, default=23, help="seed of the targets and the users")
    p.add_argument(
        "--distances",
        type=DegreeGrid(0.5, 45.0),
        default=None,
        metavar="DEG",
        help="target distances in deg, A,B,C or START:STOP:STEP (default 15,25,35)",
    )
    p.add_argument(
        "--sizes",
        type=DegreeGrid(0.5, 20.0),
        default=None,
        metavar="DEG",
        help="target radii in deg, each with every distance (default 5)",
    )
    p.add_argument(
        "--dwell",
        type=Number(float, 0.0, 10.0, unit="s"),
        default=0.5,
        metavar="S",
        help="time to hold inside a target [s]",
    )
    p.add_argument("--timeout", type=Number(float, 0.0, 60.0, low_open=True, unit="s"),
                   default=4.0, metavar="S", help="time allowed per trial [s]")  # fmt: skip
    p.add_argument("--workers", type=Number(int, 1, 64), default=min(2, os.cpu_count() or 1),
                   metavar="N", help="worker processes (1: this process)")  # fmt: skip
    p.add_argument(
        "--out",
        default="out/tac",
        metavar="DIR",
        help="folder for trials.csv, summary.json and the plots",
    )
    p.add_argument("--no-plots", action="store_true", help="write no figures")
    p.set_defaults(func=run)


def _designs(names: list[str]) -> list[str]:
    for name in names:
        if name != "all" and name not in CONTROLLERS:
            raise ConfigError(f"--design {name}: unknown design; allowed: all, "
                              f"{', '.join(CONTROLLERS)}")  # fmt: skip
    chosen = list(ALL_DESIGNS) if "all" in names else (names or ["robust"])
    for name in chosen:
        if name in DESIGN_EXTRAS:
            require_extra(DESIGN_EXTRAS[name], f"--design {name}")
    return list(dict.fromkeys(chosen))


def _user(text: str) -> UserSettings:
    if text == "default":
        return UserSettings()
    if text == "fast":
        return fast_user()
    if not text.endswith(".toml"):
        raise ConfigError(f"--user {text}: give default, fast or a USER.toml file")
    return load_user(text)


def _names(designs: list[str], plant: str, plots: bool) -> list[str]:
    figs = [f"paths-{d}-{plant}.png" for d in designs] + ["tac-bars.png"] if plots else []
    return ["trials.csv", "summary.json", *figs]


def _csv(outcomes: list[TacOutcome]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for o in outcomes:
        w.writerow([o.design, o.plant, o.index, f"{o.target[0]:.6g}", f"{o.target[1]:.6g}",
                    f"{o.tolerance:.6g}", int(o.completed), int(o.diverged), f"{o.time:.4g}",
                    f"{o.path_efficiency:.4g}", f"{o.overshoot:.4g}", f"{o.max_lag:.4g}",
                    f"{o.ringing:.4g}", f"{o.cpu_time:.3g}"])  # fmt: skip
    return buf.getvalue()


def _line(s: TacSummary) -> str:
    def f(x: float, fmt: str) -> str:
        return format(x, fmt) if math.isfinite(x) else "-"

    return (f"{s.design:<16} {s.plant:<5} {s.trials:>6} {s.completion_rate:>9.0f} % "
            f"{f(s.time, '.2f'):>8} {f(s.path_efficiency, '.2f'):>10} "
            f"{f(s.overshoot, '.1f'):>9} {s.diverged:>8}")  # fmt: skip


def _figure(out: Path, name: str, draw: Callable[[Path], object]) -> None:
    """``draw`` the figure ``name`` into ``out`` through a temporary file (atomically)."""
    tmp = out / f".{name}.part.png"
    try:
        draw(tmp)
        os.replace(tmp, out / name)
    finally:
        tmp.unlink(missing_ok=True)


def _paths_plot(
    outcomes: list[TacOutcome], design: str, args: argparse.Namespace
) -> Callable[[Path], object]:
    from softwrist.viz.tac import plot_tac_paths

    mine = [o for o in outcomes if o.design == design]
    title = f"{design}, {args.plant} plant: TAC paths (user {args.user})"
    return lambda p: plot_tac_paths(mine, p, title)


def run(args: argparse.Namespace) -> int:
    """Run the trials, print the table and write the files; 0 (bad input: exit 2)."""
    designs = _designs(args.design)
    if args.plant != "twin" and (args.twin_set or args.twin != "default"):
        raise ConfigError("--twin and --twin-set need --plant twin")
    if not args.timeout > args.dwell:
        raise ConfigError(f"--timeout {args.timeout:g} s must exceed --dwell {args.dwell:g} s")
    if args.workers > 1:
        require_extra("campaign", f"--workers {args.workers}")
    twin = twin_settings(args.twin, args.twin_set) if args.plant == "twin" else None
    user = _user(args.user)
    wrist = with_payload(load_wrist(args.wrist), True)
    distances = args.distances or [math.radians(d) for d in (15.0, 25.0, 35.0)]
    sizes = args.sizes or [math.radians(5.0)]
    trials = tac_trials(np.random.default_rng(args.seed), args.trials, distances, sizes,
                        args.dwell, args.timeout)  # fmt: skip
    out = Path(args.out)
    check_output_dir(out, "--out")
    names = _names(designs, args.plant, not args.no_plots)
    refuse_symlinks(out, names)
    tasks = [TacTask(d, k, t, wrist, user, twin) for d in designs for k, t in enumerate(trials)]
    from softwrist.campaign.tac import run_tac

    with Progress(len(tasks), "tac", unit="trial") as bar:
        outcomes = run_tac(tasks, args.workers, lambda done, _: bar.update_to(done))
    summaries = summarise(outcomes)
    print(f"TAC: {args.trials} trials per design, {args.plant} plant, rig preset with the hand, "
          f"user {args.user}")  # fmt: skip
    print(f"{'design':<16} {'plant':<5} {'trials':>6} {'completed':>11} {'time [s]':>8} "
          f"{'efficiency':>10} {'overshoot':>9} {'diverged':>8}")  # fmt: skip
    print("\n".join(_line(s) for s in summaries))
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "trials.csv", _csv(outcomes))
    doc = {"designs": summaries, "plant": args.plant, "twin": twin, "user": user,
           "trials": trials, "argv": getattr(args, "argv", []), **provenance()}  # fmt: skip
    write_text_atomic(out / "summary.json", json.dumps(jsonable(doc), indent=1) + "\n")
    if not args.no_plots:
        from softwrist.viz.tac import plot_tac_bars

        for d in designs:
            _figure(out, f"paths-{d}-{args.plant}.png", _paths_plot(outcomes, d, args))
        _figure(out, "tac-bars.png", lambda p: plot_tac_bars(summaries, p))
    print(f"wrote {', '.join(str(out / n) for n in names)}")
    return 0
