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
from softwrist.simulation.step_command import run_step, step_trials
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
