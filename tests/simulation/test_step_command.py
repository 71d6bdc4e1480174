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

from softwrist.control.live_command import LiveCommands, shaped_commands
from softwrist.control.target_shaper import SHAPER_BEND_MAX, first_motion_time
from softwrist.errors import ConfigError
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
    path = shaped_commands(WRIST, st, sp, SHAPER_BEND_MAX)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result, score = run_step(make_controller("robust", WRIST, rig=rig), WRIST, rig, path,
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
    raises=AssertionError,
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
    path = shaped_commands(WRIST, rig.actuation.stepper, rig.actuation.spring, SHAPER_BEND_MAX)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, score = run_step(make_controller("robust", WRIST, rig=rig), WRIST, rig, path, trial)
    assert not score.diverged
    assert score.t95 <= 0.8
    assert score.overshoot <= 0.05


class Recorder:
    """A stand-in design that records what its path says of the next 0.2 s at each step."""

    Ts = 0.01

    def __init__(self) -> None:
        self.seen: list[tuple[float, np.ndarray, np.ndarray, float]] = []
        self.path: LiveCommands | None = None

    def reset(self, path: LiveCommands) -> None:
        self.path = path

    def follow(self, path: LiveCommands) -> None:
        self.path = path

    def update(self, t: float, frame: object) -> object:
        assert self.path is not None and self.path.shaper is not None
        plan = self.path(t + 0.01 * np.arange(1, 21))[0]
        shaper = self.path.shaper
        self.seen.append((t, plan, shaper.target.copy(), shaper.arrival))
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
    path = shaped_commands(WRIST, rig.actuation.stepper, rig.actuation.spring, SHAPER_BEND_MAX)
    design = Recorder()
    driven = TargetDriven(design, path, commands)  # type: ignore[arg-type]
    driven.reset(path)
    for k in range(100):
        driven.update(0.01 * k, None)
    for t, preview, target, arrival in design.seen:
        given = max(c[0] for c in commands if c[0] <= t + 1e-12)
        newest = next(c[1] for c in commands if c[0] == given)
        np.testing.assert_allclose(target, newest)  # the newest target given, none later
        if t + 0.2 >= arrival:  # the preview ends at it, at rest
            np.testing.assert_allclose(preview[-1], newest, atol=1e-9)
        assert np.hypot(*preview.T).max() <= np.hypot(*newest) + 1e-9  # never beyond it


def test_a_run_longer_than_the_live_history_records_its_reference_as_it_goes() -> None:
    """A stream of 151 targets through a live path that keeps 8 segments: the run cannot
    re-read its old plans at the end, so it records the reference as it goes, and that record,
    the run and the design's commands equal those of the same run on a path that keeps
    everything, and equal that path read back afterwards at the logged times (what a run did
    before the bound); the reference ends at the move's end pose."""
    from softwrist.control.paths import LinePath
    from softwrist.control.reference import Reference
    from softwrist.simulation.rig_loop import simulate_rig
    from softwrist.simulation.step_command import TargetDriven, path_commands

    rig = rig_preset(0)
    act = rig.actuation
    move = LinePath(Reference(t0=0.1, duration=0.8), 0.4)
    commands = path_commands(move, 100.0, 1.5)
    runs, paths = [], []
    for keep in (8, len(commands) + 1):
        path = shaped_commands(WRIST, act.stepper, act.spring, SHAPER_BEND_MAX, keep=keep)
        design = make_controller("pi-travel", WRIST, rig=rig)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            runs.append(simulate_rig(WRIST, TargetDriven(design, path, commands), path, rig, 1.5))
        assert path.held <= keep
        paths.append(path)
    bounded, everything = runs
    for name in ("ux_ref", "uy_ref", "alpha_dot_ref", "ux", "uy", "v"):
        np.testing.assert_array_equal(getattr(bounded, name), getattr(everything, name))
    read_back, _, _ = paths[1](bounded.t)
    np.testing.assert_array_equal(bounded.ux_ref, read_back[:, 0])
    np.testing.assert_array_equal(bounded.uy_ref, read_back[:, 1])
    with pytest.raises(ConfigError, match="oldest segment held"):
        paths[0](bounded.t)  # the bounded path no longer holds the run's start
    end, _, _ = move(np.array([1.5]))
    np.testing.assert_allclose([bounded.ux_ref[-1], bounded.uy_ref[-1]], end[0], atol=1e-9)
