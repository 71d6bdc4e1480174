"""A simulated myoelectric user drives each design through TAC-style target trials.

Run:  .venv/bin/python benchmarks/bench_live_user.py [--trials N] [--key-trials M] [--write-figures]

The rig preset with the hand on the CC plant; the targets of ``target_trials(rng(23), N)``
(15, 25 and 35 degrees in random directions, 5 degree radius, 0.5 s dwell, 4 s timeout), each
trial with its own seed for the user and the camera. The user's velocity commands build a
live reference whose preview is the current command extrapolated (the way a live source has
to fill it). Rows: the default user and the fast user (``fast_user()``: no smoothing, no delay,
twice the gain), each driving the default design (which previews a live reference at its
present pose), the default design planning on the extrapolated preview (the design before
issue 23: the reference not announced live), the paper's design and the ``pi-travel``
baseline (the planar paper design in the target's plane). Columns: diverged (the run's
divergence, the wrist 15 degrees off the live reference, or ringing above 2 degrees),
completed, median time to target and median ringing (RMS of u - u_ref about its mean over
the second half). ``--write-figures`` writes ``docs/figures/live-user.json`` (docs/user.md).
"""

from __future__ import annotations

import argparse
import math
import statistics
import warnings

import numpy as np

from figures import load, print_table, write_figure
from softwrist.model.params import WristParams
from softwrist.simulation.controllers import make_controller
from softwrist.simulation.rig import rig_preset
from softwrist.simulation.study import with_payload
from softwrist.simulation.user import (
    TrialScore,
    UserSettings,
    fast_user,
    run_trial,
    target_trials,
)

BEND_MAX = math.radians(45.0)
#: (row label, design, reference announced live)
DESIGNS = [
    ("robust (default)", "robust", True),
    ("robust, extrapolated preview", "robust", False),
    ("paper", "paper", True),
    ("pi-travel", "pi-travel", True),
]
USERS = [("default", UserSettings()), ("fast", fast_user())]


def scores(design: str, announced: bool, user: UserSettings, n: int) -> list[TrialScore]:
    """The scores of the first ``n`` trials."""
    wrist = with_payload(WristParams(), True)
    out = []
    for trial in target_trials(np.random.default_rng(23), n):
        rig = rig_preset(trial.seed)
        gamma = math.atan2(trial.target[1], trial.target[0])  # the planar designs' plane
        ctrl = make_controller(design, wrist, gamma, rig=rig)
        _, score = run_trial(ctrl, wrist, rig, trial, "extrapolate", BEND_MAX, user, announced)
        out.append(score)
    return out


def row(label: str, who: str, s: list[TrialScore]) -> list[str]:
    """A table row of the scores ``s``."""
    done = [x.time_to_target for x in s if x.completed]
    ring = [math.degrees(x.ringing) for x in s if not x.diverged and math.isfinite(x.ringing)]
    return [
        label,
        who,
        str(len(s)),
        str(sum(x.diverged for x in s)),
        f"{100.0 * len(done) / len(s):.0f} %",
        f"{statistics.median(done):.2f}" if done else "-",
        f"{statistics.median(ring):.2f}" if ring else "-",
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--trials", type=int, default=12, help="trials per row (default 12)")
    ap.add_argument("--key-trials", type=int, default=None,
                    help="trials of the fast user's robust rows (default: --trials)")  # fmt: skip
    ap.add_argument("--write-figures", action="store_true", help="write live-user.json")
    args = ap.parse_args()
    start = load()
    columns = ["design", "user", "trials", "diverged", "completed",
               "time to target [s]", "ringing [deg]"]  # fmt: skip
    rows = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the mismatch warnings of the ringing runs
        for who, user in USERS:
            for label, design, announced in DESIGNS:
                key = who == "fast" and design == "robust" and args.key_trials is not None
                n = args.key_trials if key else args.trials
                rows.append(row(label, who, scores(design, announced, user, n)))
                print(" | ".join(rows[-1]), flush=True)
    print_table(columns, rows)
    if args.write_figures:
        write_figure(
            "live-user",
            f"benchmarks/bench_live_user.py --trials {args.trials}"
            + (f" --key-trials {args.key_trials}" if args.key_trials is not None else "")
            + " --write-figures",
            columns=columns,
            rows=rows,
            note="TAC-style trials of a simulated myoelectric user, rig preset with the hand, "
            "CC plant, the live reference's preview extrapolated from the command",
            load_at_start=start,
        )


if __name__ == "__main__":
    main()
