"""The cost of losing the preview on the paper's move: the quintic known vs streamed live.

Run:  .venv/bin/python benchmarks/bench_preview_cost.py [--designs A,B] [--write-figures]

The paper's move (the quintic 0 -> 35 degrees in 1.35 s from t = 0.5 s, ulnar), the rig preset
with the hand, CC plant, 4 s. "preview": the design follows the quintic as a known path (its
MPC previews the next 10-20 steps of it). "none": a live source streams the quintic's present
pose as a target at 100 Hz (``path_commands``), through the
shaped live path (:func:`~softwrist.control.live_command.shaped_commands`, the
:class:`~softwrist.control.target_shaper.TargetShaper` at its default bounds); the design plans
on the shaper's prediction. Per design and case: the RMSE of the true bend against the quintic
over the run, and the settling time into 2 % of the move around 35 degrees from the move's
start. ``--write-figures`` writes ``docs/figures/preview-cost.json`` (docs/controller.md).
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np

from figures import load, print_table, write_figure
from softwrist.control.live_command import shaped_commands
from softwrist.control.paths import LinePath
from softwrist.control.reference import Reference
from softwrist.control.target_shaper import SHAPER_BEND_MAX
from softwrist.model.params import WristParams
from softwrist.simulation.controllers import make_controller
from softwrist.simulation.metrics import settling_time
from softwrist.simulation.results import SimResult
from softwrist.simulation.rig import rig_preset
from softwrist.simulation.rig_loop import simulate_rig
from softwrist.simulation.step_command import TargetDriven, path_commands
from softwrist.simulation.study import with_payload

DESIGNS = ["robust", "paper", "pi-travel"]
WRIST = with_payload(WristParams(), True)
T0, DURATION, SOURCE_HZ = 0.5, 4.0, 100.0
MOVE = LinePath(Reference(t0=T0), 0.0)


def run(design: str, preview: bool) -> SimResult:
    """The paper's move with or without its preview."""
    rig = rig_preset(0)
    ctrl = make_controller(design, WRIST, 0.0, rig=rig)
    if preview:
        return simulate_rig(WRIST, ctrl, MOVE, rig, DURATION, motion_start=T0)
    path = shaped_commands(WRIST, rig.actuation.stepper, rig.actuation.spring, SHAPER_BEND_MAX)
    driven = TargetDriven(ctrl, path, path_commands(MOVE, SOURCE_HZ, DURATION))
    return simulate_rig(WRIST, driven, path, rig, DURATION, motion_start=T0)


def scores(result: SimResult) -> tuple[float, float | None]:
    """(RMSE against the quintic [rad], settling time [s] or None)."""
    u, _, _ = MOVE(result.t)
    err = np.hypot(result.ux - u[:, 0], result.uy - u[:, 1])
    return float(np.sqrt(np.mean(err**2))), settling_time(result)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--designs", default=",".join(DESIGNS), help="comma-separated designs")
    ap.add_argument("--write-figures", action="store_true", help="write preview-cost.json")
    args = ap.parse_args()
    start = load()
    columns = ["design", "preview", "RMSE [rad]", "settling [s]", "RMSE cost", "settling cost [s]"]
    rows = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the mismatch warnings of ringing runs
        for design in args.designs.split(","):
            (e1, s1), (e0, s0) = scores(run(design, True)), scores(run(design, False))
            fmt = [f"{s:.2f}" if s is not None else "not settled" for s in (s1, s0)]
            cost = f"{s0 - s1:+.2f}" if s0 is not None and s1 is not None else "-"
            rows.append([design, "known path", f"{e1:.2e}", fmt[0], "", ""])
            rows.append([design, "none (shaper)", f"{e0:.2e}", fmt[1], f"x {e0 / e1:.1f}", cost])
            print(" | ".join(rows[-2]), "\n" + " | ".join(rows[-1]), flush=True)
    print_table(columns, rows)
    if args.write_figures:
        write_figure(
            "preview-cost",
            "benchmarks/bench_preview_cost.py"
            + ("" if args.designs == ",".join(DESIGNS) else f" --designs {args.designs}")
            + " --write-figures",
            columns=columns,
            rows=rows,
            note="the paper's quintic 0-35 deg move, rig preset with the hand, CC plant: known "
            f"path vs its pose streamed live at {SOURCE_HZ:g} Hz through the target shaper",
            load_at_start=start,
        )


if __name__ == "__main__":
    main()
