"""The TAC test with the simulated myoelectric user: every design on the CC plant and the twin.

Run:  .venv/bin/python benchmarks/bench_tac.py [--trials N] [--nmpc-trials M] [--workers W]
      [--designs A,B] [--plants cc,twin] [--write-figures]

What ``softwrist tac --design all --plant cc|twin --trials N`` runs: the rig preset with the
hand, the default user (docs/user.md), the targets of ``tac_trials(rng(23), N)`` (15, 25 and 35
degrees in random directions, 5 degree radius, 0.5 s dwell, 4 s timeout; each trial its own
seed for the user and the camera), the twin with its default imperfections. Rows: each design
on each plant. Columns: trials, completed, median completion time, path efficiency and
overshoot of the completed trials, diverged (the simulator's divergence, the wrist 15 degrees
off the live reference, or ringing above 2 degrees RMS about it) and the median CPU time of a
trial in its process (the cost of a trial; the twin runs in the Python loop, the user-driven
design being a Python controller). ``--write-figures`` writes ``docs/figures/tac.json``
(README, docs/user.md).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from figures import load, print_table, write_figure
from softwrist.campaign.tac import run_tac
from softwrist.model.params import WristParams
from softwrist.simulation.mjcf import twin_preset
from softwrist.simulation.study import with_payload
from softwrist.simulation.user import UserSettings
from softwrist.simulation.user.tac import TacSummary, TacTask, summarise, tac_trials

DESIGNS = ("robust", "paper", "pi-travel", "computed-torque", "sliding-mode", "mrac", "nmpc")


def row(s: TacSummary) -> list[str]:
    """A table row of the summary ``s``."""

    def f(x: float, fmt: str) -> str:
        return format(x, fmt) if math.isfinite(x) else "-"

    label = f"{s.design} (default)" if s.design == "robust" else s.design
    return [label, s.plant, str(s.trials), f"{s.completion_rate:.0f} %", f(s.time, ".2f"),
            f(s.path_efficiency, ".3f"), f(s.overshoot, ".1f"), str(s.diverged),
            f(s.cpu_time, ".1f")]  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--trials", type=int, default=12, help="trials per design (default 12)")
    ap.add_argument("--nmpc-trials", type=int, default=None,
                    help="trials of nmpc (about 20 CPU s each; default: --trials)")  # fmt: skip
    ap.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--designs", default=",".join(DESIGNS), help="comma-separated designs")
    ap.add_argument("--plants", default="cc,twin", help="comma-separated: cc, twin")
    ap.add_argument("--write-figures", action="store_true", help="write tac.json")
    args = ap.parse_args()
    start = load()
    wrist = with_payload(WristParams(), True)
    trials = tac_trials(np.random.default_rng(23), args.trials)
    designs, plants = args.designs.split(","), args.plants.split(",")
    nmpc = args.trials if args.nmpc_trials is None else args.nmpc_trials
    tasks = [
        TacTask(d, k, t, wrist, UserSettings(), twin_preset("default") if p == "twin" else None)
        for p in plants
        for d in designs
        for k, t in enumerate(trials[:nmpc] if d == "nmpc" else trials)
    ]
    t0 = time.perf_counter()
    outcomes = run_tac(tasks, args.workers, lambda n, total: print(f"{n}/{total}", end="\r"))
    wall = time.perf_counter() - t0
    columns = ["design", "plant", "trials", "completed", "time [s]", "path efficiency",
               "overshoot [%]", "diverged", "CPU s / trial"]  # fmt: skip
    rows = [row(s) for s in summarise(outcomes)]
    print_table(columns, rows)
    print(f"{len(tasks)} trials in {wall:.0f} s wall on {args.workers} workers, load {load()}")
    if args.write_figures:
        write_figure(
            "tac",
            f"benchmarks/bench_tac.py --trials {args.trials} --workers {args.workers} "
            + (f"--nmpc-trials {nmpc} " if nmpc != args.trials else "")
            + f"--designs {args.designs} --plants {args.plants} --write-figures",
            columns=columns,
            rows=rows,
            note="TAC test of the simulated myoelectric user (default), rig preset with the "
            f"hand, CC plant and MuJoCo twin (default imperfections); {len(tasks)} trials in "
            f"{wall:.0f} s wall on {args.workers} workers",
            load_at_start=start,
        )


if __name__ == "__main__":
    main()
