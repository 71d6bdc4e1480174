"""The robust design's observer: the disturbance gain while the plan moves (``q_d_moving``)
and at rest (``q_d``)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from softwrist.control.disturbance_observer import DelayedESO, ObserverSettings

M0, K, BETA, DT = 2e-3, 0.9, 1e-3, 1e-3  # a slow mode (3.4 Hz): the dynamic filter
BASE = ObserverSettings(latency_s=0.0, smoothing_s=0.0, stiffness_gain=0.0)


def correction(settings: ObserverSettings, speed: float) -> np.ndarray:
    """(e, e', d0) after one frame 1 mrad off a plan moving at ``speed`` [rad/s]."""
    obs = DelayedESO(settings, M0, K, BETA, DT)
    assert obs.dynamic
    plan = np.array([0.2, 0.0])
    obs.correct(0.0, 0.0, plan + np.array([1e-3, 0.0]), plan, np.array([speed, 0.0]))
    return np.asarray(obs.z[:, 0].copy())


def test_a_moving_plan_uses_the_gain_of_the_larger_disturbance_intensity() -> None:
    s = replace(BASE, q_d=0.02, q_d_moving=0.035, moving_speed=0.05)
    # The same frame: at rest the gain of q_d, moving that of q_d_moving, each the
    # steady-state Kalman gain of an observer designed with only that intensity.
    rest_only = replace(s, q_d_moving=0.0)
    moving_only = replace(s, q_d=0.035, q_d_moving=0.0)
    np.testing.assert_array_equal(correction(s, 0.0), correction(rest_only, 0.0))
    np.testing.assert_array_equal(correction(s, 0.049), correction(rest_only, 0.049))
    np.testing.assert_array_equal(correction(s, 0.051), correction(moving_only, 0.051))
    # A larger random walk of d0: the filter trusts the frame more for d0 (faster).
    assert correction(s, 1.0)[2] > 1.2 * correction(s, 0.0)[2] > 0


def test_without_a_plan_rate_the_rest_gain() -> None:
    s = replace(BASE, q_d_moving=0.1)
    a = DelayedESO(s, M0, K, BETA, DT)
    b = DelayedESO(replace(s, q_d_moving=0.0), M0, K, BETA, DT)
    plan = np.array([0.2, 0.0])
    a.correct(0.0, 0.0, plan + 1e-3, plan)
    b.correct(0.0, 0.0, plan + 1e-3, plan)
    np.testing.assert_array_equal(a.z, b.z)


def test_the_moving_settings_are_checked() -> None:
    with pytest.raises(ValueError, match="observer.q_d_moving"):
        ObserverSettings(q_d_moving=-1.0)
    with pytest.raises(ValueError, match="observer.moving_speed"):
        ObserverSettings(moving_speed=-0.1)
