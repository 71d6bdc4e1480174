"""The target shaper's minima for the rig preset with the hand, and what a replan costs.

Run:  .venv/bin/python benchmarks/bench_shaper_plan.py [--replans N] [--write-figures]

``N`` random replans (targets uniform in the 45 degree disc, each from the state the previous
plan is in 0-0.3 s after it: moving, accelerating) of the
:class:`~softwrist.control.target_shaper.TargetShaper` at its default bounds for the rig preset
with the hand; then the 20-point preview a design evaluates every MPC period. Table: median and
99th percentile wall-clock time per call [us]. Values: the motors' minima of a 35 degree move
along a tendon (``motor_minimum_time`` to 100, 95 and 10 %, ``first_motion_time`` to 10 %)
[s]. ``--write-figures`` writes
``docs/figures/shaper-plan.json`` (docs/shaper.md).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from figures import load, print_table, write_figure
from softwrist.control.target_shaper import (
    TargetShaper,
    first_motion_time,
    motor_minimum_time,
    shaper_limits,
)
from softwrist.model.params import WristParams
from softwrist.simulation.rig import rig_preset
from softwrist.simulation.study import with_payload


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--replans", type=int, default=2000, help="replans timed (default 2000)")
    ap.add_argument("--write-figures", action="store_true", help="write shaper-plan.json")
    args = ap.parse_args()
    start = load()
    act = rig_preset().actuation
    wrist = with_payload(WristParams(), True)
    shaper = TargetShaper(shaper_limits(wrist, act.stepper, act.spring))
    phi = wrist.tendons.angles[0]
    move = math.radians(35.0) * np.array([math.cos(phi), math.sin(phi)])
    minima = {
        f"move_{int(100 * f)}": f"{motor_minimum_time(wrist, act.stepper, act.spring, move, f):.2f}"
        for f in (1.0, 0.95, 0.1)
    }
    minima["first_10"] = f"{first_motion_time(wrist, act.stepper, act.spring, move):.2f}"
    print(minima)
    rng = np.random.default_rng(3)
    plan, preview = [], []
    t = 0.0
    for _ in range(args.replans):
        a, g = shaper.limits.bend_max * math.sqrt(rng.uniform()), rng.uniform(0, 2 * math.pi)
        t += float(rng.uniform(0.0, 0.3))
        c0 = time.perf_counter()
        shaper.command(t, (a * math.cos(g), a * math.sin(g)))
        c1 = time.perf_counter()
        shaper(t + 0.01 * np.arange(1, 21))
        c2 = time.perf_counter()
        plan.append(c1 - c0)
        preview.append(c2 - c1)
    columns = ["call", "calls", "median [us]", "p99 [us]"]
    rows = [
        [name, str(len(x)), f"{1e6 * np.median(x):.0f}", f"{1e6 * np.percentile(x, 99):.0f}"]
        for name, x in (("replan (Ruckig)", plan), ("20-point preview", preview))
    ]
    print_table(columns, rows)
    if args.write_figures:
        write_figure(
            "shaper-plan",
            f"benchmarks/bench_shaper_plan.py --replans {args.replans} --write-figures",
            columns=columns,
            rows=rows,
            values=minima,
            note="the motors' minima of a 35 degree move along a tendon [s]; wall-clock cost of the target shaper's replan and of a design's preview of it",
            load_at_start=start,
        )


if __name__ == "__main__":
    main()
