"""One live step of the default design, isolated: where its overshoot on short moves comes from.

Run:  .venv/bin/python benchmarks/bench_small_step.py [--sizes 8,12,20,35] [--write-figures]

The default design (``robust``) on the rig preset with the hand, CC plant, given one target
through the :class:`~softwrist.control.target_shaper.TargetShaper` (no preview) at 0.3 s,
0.7 rad from ux, camera seed 1, for each step size. Per step, on the tendon that shortens most
(the agonist):

* the overshoot of the true bending along the step, and the peak lead of the wrist over the
  design's plan during the move (both in per cent of the step);
* the stepper lead the design adds to the travel, x' |x'| / (2 A) with x' its one-inner-step
  rate of the travel (``RobustController._stopping_lead``), at its peak;
* at that peak, the rate x' the lead was computed from, sqrt(2 A lead), beside the travel's
  own mean rate over one MPC period (x_bar', the central difference of the unled travel over
  one MPC period, which sees the inertial tension M v / k_t change where the plan's
  acceleration v steps, at the periods' boundaries; the one-step rate inside a period does
  not);
* the peak of the motor's travel ahead of the travel the design wants (the unled one), the
  motor's travel read off the plant, B^T u + F / k_t of the true bend u and tension F, and what
  that does to the tension (true tension less the design's, peak).

``--write-figures`` writes ``docs/figures/small-step.json`` (docs/shaper.md, "Why short moves
overshoot").
"""

from __future__ import annotations

import argparse
import math
import time
import warnings

import numpy as np

from figures import load, print_table, write_figure
from softwrist.control.command import Command, Frame
from softwrist.control.live_command import shaped_commands
from softwrist.control.robust import RobustController
from softwrist.control.target_shaper import SHAPER_BEND_MAX
from softwrist.model.actuation import tendon_travel
from softwrist.model.params import WristParams
from softwrist.simulation.controllers import robust_settings
from softwrist.simulation.rig import rig_preset
from softwrist.simulation.step_command import StepTrial, run_step
from softwrist.simulation.study import with_payload

WRIST = with_payload(WristParams(), True)
DIRECTION = 0.7  # [rad] from ux
T_COMMAND = 0.3  # [s]
SEED = 1


class Recorded(RobustController):
    """The default design, recording at every step its plan, its command and the travel it
    wants before the stepper lead."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self.log: list[tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []

    def update(self, t: float, frame: Frame | None) -> Command:
        """:meth:`RobustController.update`, recorded: (t, u_p, travel, unled travel, F)."""
        cmd = super().update(t, frame)
        u, _, _ = self.plan(t)
        unled = tendon_travel(cmd.tensions, self.taut_travel(u), self.settings.tendon_stiffness)
        self.log.append((t, u, np.array(cmd.travel), unled, np.array(cmd.tensions)))
        return cmd


def measure(size_deg: float) -> list[str]:
    """The table row of one step of ``size_deg`` [deg] (module docstring)."""
    rig = rig_preset(SEED)
    settings = robust_settings(rig)
    ctrl = Recorded(WRIST, settings)
    st, sp = rig.actuation.stepper, rig.actuation.spring
    path = shaped_commands(WRIST, st, sp, SHAPER_BEND_MAX)
    shaper = path.shaper
    assert shaper is not None
    goal = math.radians(size_deg) * np.array([math.cos(DIRECTION), math.sin(DIRECTION)])
    result, score = run_step(ctrl, WRIST, rig, path, StepTrial(tuple(goal), T_COMMAND, SEED))
    t = np.array([row[0] for row in ctrl.log])
    plan = np.array([row[1] for row in ctrl.log])
    travel = np.array([row[2] for row in ctrl.log])
    unled = np.array([row[3] for row in ctrl.log])
    tension = np.array([row[4] for row in ctrl.log])
    i = int(np.argmax(unled[-1] - unled[0]))  # the agonist
    accel, k_t = settings.stepper_accel, settings.tendon_stiffness
    every = round(settings.mpc.Ts / settings.Ts)
    # the unled travel's mean rate over one MPC period, centred
    x = unled[:, i]
    mean_rate = np.zeros_like(x)
    half = every // 2
    mean_rate[half:-half] = (x[2 * half :] - x[: -2 * half]) / (t[2 * half :] - t[: -2 * half])
    applied_lead = travel[:, i] - x
    # the motor's travel from the plant: B^T u + F / k_t (the tendon taut)
    u_true = np.column_stack([np.interp(t, result.t, result.ux), np.interp(t, result.t, result.uy)])
    f_true = np.interp(t, result.t, result.tensions[:, i])
    motor = (u_true @ ctrl.B[:, i]) + f_true / k_t
    d2 = float(goal @ goal)
    s_true = (u_true @ goal) / d2
    s_plan = (plan @ goal) / d2
    move = (t >= T_COMMAND) & (t <= T_COMMAND + shaper.duration)
    k = int(np.argmax(np.where(move, applied_lead, -np.inf)))  # the lead's peak
    lead_rate = math.sqrt(2 * accel * max(float(applied_lead[k]), 0.0))
    return [
        f"{size_deg:g}",
        f"{100 * score.overshoot:.1f}",
        f"{100 * float(np.max((s_true - s_plan)[move])):.1f}",
        f"{1e3 * float(np.max(applied_lead[move])):.2f}",
        f"{1e3 * lead_rate:.1f}",
        f"{1e3 * float(mean_rate[k]):.1f}",
        f"{1e3 * float(np.max((motor - x)[move])):.2f}",
        f"{float(np.max((f_true - tension[:, i])[move])):.2f}",
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", default="8,12,20,35", help="step sizes [deg], comma-separated")
    ap.add_argument("--write-figures", action="store_true", help="write small-step.json")
    args = ap.parse_args()
    start = load()
    columns = ["step [deg]", "overshoot [%]", "wrist ahead of plan, peak [%]",
               "stepper lead applied, peak [mm]", "the lead's rate there [mm/s]",
               "travel's mean rate there [mm/s]",
               "motor ahead of wanted travel, peak [mm]",
               "agonist tension over the design's, peak [N]"]  # fmt: skip
    rows = []
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the mismatch warnings of ringing runs
        for size in args.sizes.split(","):
            rows.append(measure(float(size)))
            print(" | ".join(rows[-1]), flush=True)
    print_table(columns, rows)
    print(f"{time.perf_counter() - t0:.0f} s")
    if args.write_figures:
        write_figure(
            "small-step",
            "benchmarks/bench_small_step.py"
            + ("" if args.sizes == "8,12,20,35" else f" --sizes {args.sizes}")
            + " --write-figures",
            columns=columns,
            rows=rows,
            note="one live step of the default design through the target shaper, rig preset "
            "with the hand, CC plant, 0.7 rad from ux, camera seed 1",
            load_at_start=start,
        )


if __name__ == "__main__":
    main()
