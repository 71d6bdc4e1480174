"""The default design on step commands without preview, through the shaper, on the CC plant.

Issue 23's done-criterion on the rig preset with the hand: a 35 degree step given at a random
instant in a random direction reaches 95 % within 0.8 s, overshoots by at most 5 %, keeps the
tendons within their limit, and reaches 10 % of the motion at most 40 ms after the least time
the motors' full acceleration allows the wrist with its hand
(:func:`~softwrist.control.target_shaper.first_motion_time`, a lower bound). The truth is the
CC plant's true bending; the design learns of the step only when it is given.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from softwrist.control.target_shaper import TargetShaper, first_motion_time, shaper_limits
from softwrist.model.params import WristParams
from softwrist.simulation.controllers import make_controller
from softwrist.simulation.rig import rig_preset
from softwrist.simulation.step_command import StepTrial, run_step, step_trials
from softwrist.simulation.study import with_payload

WRIST = with_payload(WristParams(), True)
TRIALS = step_trials(np.random.default_rng(5), 2, (math.radians(35.0),))


@pytest.mark.parametrize("k", range(len(TRIALS)))
def test_the_default_design_meets_the_step_command_criterion(k: int) -> None:
    trial = TRIALS[k]
    rig = rig_preset(trial.seed)
    st, sp = rig.actuation.stepper, rig.actuation.spring
    shaper = TargetShaper(shaper_limits(WRIST, st, sp))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result, score = run_step(make_controller("robust", WRIST, rig=rig), WRIST, rig, shaper,
                                 trial)  # fmt: skip
    assert not score.diverged
    # the design did not move before the command: it had no preview of it
    before = result.t < trial.t_command
    assert np.hypot(result.ux[before], result.uy[before]).max() < math.radians(1.0)
    assert score.t95 <= 0.8
    assert score.overshoot <= 0.05
    assert score.tension_max <= WRIST.tendons.tension_max
    least = first_motion_time(WRIST, st, sp, trial.target, 0.1)
    assert least <= score.t10 <= least + 0.040


@pytest.mark.xfail(
    strict=True,
    reason="short moves overshoot: the stepper lead is computed from the travel's rate inside "
    "one MPC period, which misses the inertial tension's steps at the periods' boundaries; "
    "the observer's disturbance gain while the plan moves adds the rest (docs/shaper.md, "
    "'Why short moves overshoot')",
)
def test_the_default_design_holds_its_overshoot_on_a_12_degree_step() -> None:
    # the 35 degree criterion, on the short move of issue 23's measurement: 12 degrees, 0.7 rad
    # from ux, at 0.3 s (benchmarks/bench_small_step.py isolates the same step)
    goal = math.radians(12.0) * np.array([math.cos(0.7), math.sin(0.7)])
    trial = StepTrial((float(goal[0]), float(goal[1])), 0.3, 1)
    rig = rig_preset(trial.seed)
    shaper = TargetShaper(shaper_limits(WRIST, rig.actuation.stepper, rig.actuation.spring))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, score = run_step(make_controller("robust", WRIST, rig=rig), WRIST, rig, shaper, trial)
    assert not score.diverged
    assert score.t95 <= 0.8
    assert score.overshoot <= 0.05


class Recorder:
    """A stand-in design that records what its path says of the next 0.2 s at each step."""

    Ts = 0.01

    def __init__(self) -> None:
        self.seen: list[tuple[float, np.ndarray, np.ndarray, float]] = []
        self.path: TargetShaper | None = None

    def reset(self, path: TargetShaper) -> None:
        self.path = path

    def follow(self, path: TargetShaper) -> None:
        self.path = path

    def update(self, t: float, frame: object) -> object:
        assert self.path is not None
        plan = self.path(t + 0.01 * np.arange(1, 21))[0]
        self.seen.append((t, plan, self.path.target.copy(), self.path.arrival))
        return None


def test_a_stream_of_targets_reaches_the_design_only_when_given() -> None:
    from softwrist.control.paths import LinePath
    from softwrist.control.reference import Reference
    from softwrist.simulation.step_command import TargetDriven, path_commands

    move = LinePath(Reference(t0=0.1, duration=0.5), 0.3)
    commands = path_commands(move, 50.0, 1.0)
    assert [c[0] for c in commands] == pytest.approx(np.arange(0.0, 1.0 + 1e-9, 0.02))
    np.testing.assert_allclose(commands[10][1], move(np.array([0.2]))[0][0])
    rig = rig_preset(0)
    shaper = TargetShaper(shaper_limits(WRIST, rig.actuation.stepper, rig.actuation.spring))
    design = Recorder()
    driven = TargetDriven(design, shaper, commands)  # type: ignore[arg-type]
    driven.reset(shaper)
    for k in range(100):
        driven.update(0.01 * k, None)
    for t, preview, target, arrival in design.seen:
        given = max(c[0] for c in commands if c[0] <= t + 1e-12)
        newest = next(c[1] for c in commands if c[0] == given)
        np.testing.assert_allclose(target, newest)  # the newest target given, none later
        if t + 0.2 >= arrival:  # the preview ends at it, at rest
            np.testing.assert_allclose(preview[-1], newest, atol=1e-9)
        assert np.hypot(*preview.T).max() <= np.hypot(*newest) + 1e-9  # never beyond it
