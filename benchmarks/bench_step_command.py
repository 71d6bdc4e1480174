"""Step commands without preview: each design on the shaper's prediction of a live target.

Run:  .venv/bin/python benchmarks/bench_step_command.py [--steps N] [--designs A,B]
      [--plant cc|twin] [--write-figures]

The rig preset with the hand on the CC plant (``--plant twin``: on the MuJoCo twin,
``WristTwin`` at its default settings, the design's model still the CC one). Each design is given, at a random time (0.2-0.6
s) and with no preview, a target in a random direction (``step_trials(rng(23), N)``): N steps
of 35 degrees and N of sizes uniform in 10-45 degrees, through the
:class:`~softwrist.control.target_shaper.TargetShaper` at its default bounds; the design plans
on the shaper's own prediction. Per design and set: the time from the command to 95 % of the
step (median and largest), the overshoot (largest), the peak tendon tension against the
limit, and the time to 10 % of the motion (largest) beside the two minima of
``control.target_shaper``: the motors' trapezoid on a wrist without inertia and the bound
that the motors' full acceleration puts on the wrist with its hand on the tendons; the delay
the shaper plus the controller add is the measured time less the second, and the shaper's own
share is its reference's time to 10 % less the first (what it adds to a profile the motors
could run). ``--write-figures`` writes ``docs/figures/step-command.json``
(``step-command-twin.json`` on the twin; docs/shaper.md).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
import warnings

import numpy as np

from figures import load, print_table, write_figure
from softwrist.control.live_command import shaped_commands
from softwrist.control.target_shaper import (
    SHAPER_BEND_MAX,
    first_motion_time,
    motor_minimum_time,
    shaper_limits,
)
from softwrist.model.params import WristParams
from softwrist.simulation.controllers import make_controller
from softwrist.simulation.rig import rig_preset
from softwrist.simulation.step_command import StepScore, StepTrial, run_step, step_trials
from softwrist.simulation.study import with_payload
from softwrist.simulation.twin import WristTwin

DESIGNS = ["robust", "paper", "pi-travel", "computed-torque", "sliding-mode", "mrac"]
WRIST = with_payload(WristParams(), True)


def scores(
    design: str, trials: list[StepTrial], twin: bool = False
) -> tuple[list[StepScore], list[float]]:
    """The scores of ``design`` on ``trials`` (on the twin if ``twin``) and each trial's
    least time to 10 % [s]."""
    out, minima = [], []
    for trial in trials:
        rig = rig_preset(trial.seed)
        st, sp = rig.actuation.stepper, rig.actuation.spring
        gamma = math.atan2(trial.target[1], trial.target[0])  # the planar designs' plane
        ctrl = make_controller(design, WRIST, gamma, rig=rig)
        path = shaped_commands(WRIST, st, sp, SHAPER_BEND_MAX)
        plant = WristTwin(WRIST) if twin else WRIST
        _, score = run_step(ctrl, plant, rig, path, trial)
        out.append(score)
        minima.append(first_motion_time(WRIST, st, sp, trial.target, 0.1))
    return out, minima


def ms(x: float) -> str:
    """Seconds as whole milliseconds."""
    return f"{1e3 * x:.0f}" if math.isfinite(x) else "-"


def row(design: str, label: str, trials: list[StepTrial], s: list[StepScore], m10: list[float]):
    """A table row."""
    st = rig_preset().actuation
    quasi95 = [motor_minimum_time(WRIST, st.stepper, st.spring, t.target, 0.95) for t in trials]
    quasi10 = [motor_minimum_time(WRIST, st.stepper, st.spring, t.target, 0.1) for t in trials]
    t95 = [x.t95 for x in s]
    reached = [x for x in t95 if math.isfinite(x)]
    added = [x.t10 - m for x, m in zip(s, m10, strict=True)]
    shaper = [x.t10_reference - m for x, m in zip(s, quasi10, strict=True)]
    return [
        design,
        label,
        f"{len(s)} ({sum(x.diverged for x in s)})",
        f"{statistics.median(reached):.2f} / {max(reached):.2f}" if reached else "-",
        f"{max(quasi95):.2f}",
        f"{len(reached)} of {len(s)}",
        f"{100 * max(x.overshoot for x in s):.1f}",
        f"{max(x.tension_max for x in s):.1f} / {WRIST.tendons.tension_max:g}",
        f"{ms(max(x.t10 for x in s))}",
        f"{ms(max(m10))}",
        f"{ms(statistics.median(added))} / {ms(max(added))}",
        f"{ms(max(shaper))}",
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=8, help="steps per set and design (default 8)")
    ap.add_argument("--designs", default=",".join(DESIGNS), help="comma-separated designs")
    ap.add_argument("--plant", choices=("cc", "twin"), default="cc", help="plant (default cc)")
    ap.add_argument("--write-figures", action="store_true", help="write step-command.json")
    args = ap.parse_args()
    start = load()
    sets = [
        ("35 deg", step_trials(np.random.default_rng(23), args.steps, (math.radians(35.0),))),
        ("10-45 deg", step_trials(np.random.default_rng(24), args.steps)),
    ]
    columns = ["design", "steps", "runs (diverged)", "to 95 % [s] median / max",
               "motors' min. to 95 % [s]", "reached 95 %", "overshoot max [%]",
               "peak tension / limit [N]", "to 10 % max [ms]", "motors' min. to 10 % [ms]",
               "added delay median / max [ms]", "shaper's share max [ms]"]  # fmt: skip
    rows = []
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the mismatch warnings of ringing runs
        for design in args.designs.split(","):
            for label, trials in sets:
                s, m10 = scores(design, trials, args.plant == "twin")
                rows.append(row(design, label, trials, s, m10))
                print(" | ".join(rows[-1]), flush=True)
    print_table(columns, rows)
    print(f"{time.perf_counter() - t0:.0f} s")
    if args.write_figures:
        lim = shaper_limits(WRIST, rig_preset().actuation.stepper, rig_preset().actuation.spring)
        twin = args.plant == "twin"
        write_figure(
            "step-command-twin" if twin else "step-command",
            f"benchmarks/bench_step_command.py --steps {args.steps}"
            + ("" if args.designs == ",".join(DESIGNS) else f" --designs {args.designs}")
            + (" --plant twin" if twin else "")
            + " --write-figures",
            columns=columns,
            rows=rows,
            values={
                "velocity": f"{lim.velocity:.2f}",
                "acceleration": f"{lim.acceleration:.2f}",
                "braking": f"{lim.braking:.2f}",
                "jerk": f"{lim.jerk:.0f}",
            },
            note="step commands through the target shaper, no preview, rig preset with the "
            + ("hand, MuJoCo twin" if twin else "hand, CC plant"),
            load_at_start=start,
        )


if __name__ == "__main__":
    main()
