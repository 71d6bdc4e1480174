"""Stepper conversions, the series-elastic tendon and the trapezoidal move against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from softwrist.errors import ConfigError
from softwrist.model.actuation import (
    StepperConfig,
    TendonSpringConfig,
    clip_steps,
    move_duration,
    step_towards,
    steps_for_tension,
    steps_from_travel,
    tension_from_travel,
    travel_for_tension,
    travel_from_steps,
)

CFG = StepperConfig()


def test_one_revolution_is_one_pulley_circumference() -> None:
    circumference = 2 * math.pi * 0.008
    assert steps_from_travel(circumference, CFG) == 200 * 16
    assert travel_from_steps(3200, CFG) == pytest.approx(circumference, rel=1e-12)
    assert CFG.steps_per_metre == pytest.approx(3200 / circumference)


@given(st.lists(st.integers(-(10**6), 10**6), min_size=4, max_size=4))
def test_steps_travel_round_trip(steps: list[int]) -> None:
    np.testing.assert_array_equal(steps_from_travel(travel_from_steps(steps, CFG), CFG), steps)


def test_clip_steps_to_limits() -> None:
    out = clip_steps([-1e9, 0.4, 6400.6, 10], CFG)
    np.testing.assert_array_equal(out, [-6400, 0, 6400, 10])
    assert out.dtype == np.int64


def test_tension_is_zero_when_slack_and_linear_when_taut() -> None:
    k = 2000.0
    tension = tension_from_travel([0.0, 0.001, 0.002, 0.005], 0.002, k)
    np.testing.assert_allclose(tension, [0.0, 0.0, 0.0, k * 0.003])


@given(
    st.floats(0.0, 200.0),
    st.floats(-0.05, 0.05),
    st.floats(10.0, 1e5),
)
def test_travel_for_tension_inverts_tension_from_travel(t: float, dl: float, k: float) -> None:
    travel = travel_for_tension(t, dl, k)
    assert tension_from_travel(travel, dl, k) == pytest.approx(t, abs=1e-9 * (1 + k))


def test_steps_for_tension_closed_form_and_clipping() -> None:
    spring = TendonSpringConfig(k_t_n_per_m=2000.0)
    steps = steps_for_tension([0.0, 10.0, 20.0, 1e6], [0.0, 0.001, -0.002, 0.0], CFG, spring)
    expected = np.rint(np.array([0.0, 0.001 + 0.005, -0.002 + 0.01, 0.0]) * CFG.steps_per_metre)
    np.testing.assert_array_equal(steps[:3], expected[:3])
    assert steps[3] == CFG.max_position_steps


def test_negative_tension_is_refused() -> None:
    with pytest.raises(ConfigError, match="tension"):
        travel_for_tension([1.0, -0.1], 0.0, 2000.0)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"pulley_radius_m": 0.0}, "pulley_radius_m"),
        ({"microsteps": 0}, "microsteps"),
        ({"max_speed_steps_s": math.nan}, "max_speed_steps_s"),
        ({"min_position_steps": 10, "max_position_steps": 10}, "max_position_steps"),
    ],
)
def test_stepper_config_validation_names_the_field(kwargs: dict[str, float], field: str) -> None:
    with pytest.raises(ConfigError, match=field):
        StepperConfig(**kwargs)  # type: ignore[arg-type]


def test_spring_config_validation() -> None:
    with pytest.raises(ConfigError, match=r"k_t_n_per_m.*-1"):
        TendonSpringConfig(k_t_n_per_m=-1.0)


def test_move_duration_closed_forms() -> None:
    v, a = 4000.0, 20000.0
    assert move_duration(1000.0, v, a) == pytest.approx(1000 / v + v / a)  # trapezoid
    assert move_duration(100.0, v, a) == pytest.approx(2 * math.sqrt(100 / a))  # triangle
    boundary = v * v / a  # both forms agree where the trapezoid has no cruise
    assert move_duration(boundary, v, a) == pytest.approx(2 * math.sqrt(boundary / a))


def simulate(
    start: np.ndarray, v0: np.ndarray, target: np.ndarray, dt: float, vmax: float, amax: float
) -> tuple[np.ndarray, float, float, float]:
    """Step until every motor rests at its target; returns arrival times and peak v, a."""
    p, v = start.astype(float), v0.astype(float)
    arrival = np.full(p.shape, np.nan)
    peak_v = peak_a = 0.0
    for k in range(1, 200_000):
        v_prev = v
        p, v = step_towards(p, v, target, dt, vmax, amax)
        peak_v = max(peak_v, float(np.max(np.abs(v))))
        peak_a = max(peak_a, float(np.max(np.abs(v - v_prev))) / dt)
        arrived = (p == target) & (v == 0.0) & np.isnan(arrival)
        arrival[arrived] = k * dt
        if not np.any(np.isnan(arrival)):
            break
    return arrival, peak_v, peak_a, k * dt


@settings(max_examples=25, deadline=None)
@given(
    st.lists(st.floats(-3000.0, 3000.0).map(round), min_size=4, max_size=4),
    st.floats(2000.0, 20000.0),
    st.floats(10000.0, 200000.0),
    st.sampled_from([0.001, 0.002, 0.004]),
)
def test_rest_to_rest_move_meets_the_closed_form_and_the_limits(
    distances: list[float], vmax: float, amax: float, dt: float
) -> None:
    target = np.array(distances, dtype=float)
    arrival, peak_v, peak_a, _ = simulate(np.zeros(4), np.zeros(4), target, dt, vmax, amax)
    predicted = move_duration(target, vmax, amax)
    assert np.all(arrival >= predicted - 1e-9)
    assert np.all(arrival <= predicted + dt + 1e-9)
    assert peak_v <= vmax * (1 + 1e-9)
    assert peak_a <= amax * (1 + 1e-9)


@settings(max_examples=25, deadline=None)
@given(
    st.floats(-3000.0, 3000.0),
    st.floats(-12000.0, 12000.0),
    st.floats(0.0, 0.05),
)
def test_moving_start_respects_the_limits_and_arrives(x: float, v0: float, dt: float) -> None:
    vmax, amax, step = 4000.0, 20000.0, 0.004
    target = np.array([x])
    # Exact integration: one long step equals many short ones.
    p_long, v_long = step_towards(np.array([0.0]), np.array([v0]), target, dt, vmax, amax)
    p, v = np.array([0.0]), np.array([v0])
    for _ in range(10):
        p, v = step_towards(p, v, target, dt / 10, vmax, amax)
    np.testing.assert_allclose([p[0], v[0]], [p_long[0], v_long[0]], atol=1e-6)
    arrival, peak_v, peak_a, _ = simulate(np.array([0.0]), np.array([v0]), target, step, vmax, amax)
    assert np.isfinite(arrival[0])
    assert peak_a <= amax * (1 + 1e-9)
    assert peak_v <= max(vmax, abs(v0)) * (1 + 1e-9)


def test_rest_start_never_overshoots() -> None:
    p, v = np.zeros(1), np.zeros(1)
    positions = []
    for _ in range(1000):
        p, v = step_towards(p, v, np.array([777.0]), 0.001, 4000.0, 20000.0)
        positions.append(p[0])
    assert np.all(np.diff(positions) >= 0)
    assert max(positions) == 777.0


def test_invalid_step_arguments() -> None:
    with pytest.raises(ConfigError, match="dt"):
        step_towards(0.0, 0.0, 1.0, -0.1, 1.0, 1.0)
    with pytest.raises(ConfigError, match="max_accel"):
        step_towards(0.0, 0.0, 1.0, 0.1, 1.0, 0.0)
