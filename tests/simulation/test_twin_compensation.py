"""The robust design's capstan-friction compensation (measured on the twin: docs/twin.md)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from softwrist.control.command import Frame
from softwrist.control.paths import LinePath
from softwrist.control.reference import Reference
from softwrist.control.robust import RobustController, RobustSettings
from softwrist.model.params import WristParams

WRIST = WristParams()
PATH = LinePath(Reference(kind="quintic", target=math.radians(35.0), duration=1.3), 0.0)


def commands(
    settings: RobustSettings, until: float, wrist: WristParams = WRIST
) -> tuple[np.ndarray, ...]:
    ctrl = RobustController(wrist, settings)
    ctrl.reset(PATH)
    cmd = None
    for k in range(round(until / 1e-3) + 1):
        t = k * 1e-3
        cmd = ctrl.update(t, Frame(t, PATH(np.array([t]))[0][0]))
    assert cmd is not None
    u, ud, _ = ctrl.plan(until)
    return cmd.tensions, cmd.travel, u, ud, ctrl.B


def test_the_motor_pulls_through_the_capstan_loss() -> None:
    # Mid-move (0.65 s): tendons 5 and 4 shorten (pulling towards gamma = 0), 1 and 2 pay out.
    base = RobustSettings(step_size=0.0)
    f0, x0, u, ud, b = commands(base, 0.65)
    mu = 0.2
    f1, x1, *_ = commands(replace(base, friction=mu), 0.65)
    rate = b.T @ ud
    assert np.all(rate[2:] > 5e-3) and np.all(rate[:2] < -5e-3)  # beyond friction_speed
    wrap = math.hypot(*u)
    sigma = np.tanh(rate / base.friction_speed)  # 1 to 1e-8 here
    np.testing.assert_allclose(f1, f0 * np.exp(mu * wrap * sigma), rtol=1e-3)
    assert np.all(f1[2:] > f0[2:] * 1.05) and np.all(f1[:2] < f0[:2])
    # The tendons realise the new tensions: travel moves by the tension change over k_t.
    np.testing.assert_allclose(x1 - x0, (f1 - f0) / base.tendon_stiffness, atol=1e-12)


def test_no_compensation_by_default() -> None:
    assert RobustSettings().friction is None  # the wrist's identified mu
    assert RobustController(WRIST, RobustSettings()).friction == 0.0  # none identified
    with pytest.raises(Exception, match="robust.friction"):
        RobustSettings(friction=-0.1)


def test_the_wrists_identified_friction_is_compensated() -> None:
    # identify --fit-friction writes tendons.friction; the default design reads it.
    base = RobustSettings(step_size=0.0)
    f_set, x_set, *_ = commands(replace(base, friction=0.15), 0.65)
    identified = replace(WRIST, tendons=replace(WRIST.tendons, friction=0.15))
    f_wrist, x_wrist, *_ = commands(base, 0.65, identified)
    f_off, *_ = commands(replace(base, friction=0.0), 0.65, identified)  # 0 in the settings: off
    np.testing.assert_array_equal(f_wrist, f_set)
    np.testing.assert_array_equal(x_wrist, x_set)
    assert np.max(np.abs(f_off - f_set)) > 0.1
