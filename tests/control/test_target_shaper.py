"""The online reference shaper against closed forms and its own bounds.

Truths: the duration of a time-optimal rest-to-rest jerk-limited move in closed form (its four
cases: velocity and acceleration bounds reached or not), the per-axis bounds in the tendons'
frame and the motors' travel computed tendon by tendon from the CC geometry, and continuity
of position, rate and acceleration across a replan (a finite difference of the plan itself).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from softwrist.control.target_shaper import (
    ShaperLimits,
    TargetShaper,
    motor_minimum_time,
    shaper_limits,
)
from softwrist.errors import ConfigError
from softwrist.model.actuation import StepperConfig, TendonSpringConfig, move_duration
from softwrist.model.params import WristParams
from softwrist.simulation.study import with_payload

WRIST = with_payload(WristParams(), True)


def rest_to_rest(d: float, v: float, a: float, j: float) -> float:
    """Duration [s] of the time-optimal jerk-limited rest-to-rest move of ``d`` (closed form)."""
    if v * j >= a * a:  # the acceleration bound is reached before the velocity bound
        if d >= v * (v / a + a / j):
            return d / v + v / a + a / j
        if d >= 2.0 * a**3 / j**2:
            vp = 0.5 * (-a * a / j + math.sqrt((a * a / j) ** 2 + 4.0 * a * d))
            return 2.0 * (vp / a + a / j)
        return 4.0 * (d / (2.0 * j)) ** (1.0 / 3.0)
    if d >= 2.0 * v * math.sqrt(v / j):
        return d / v + 2.0 * math.sqrt(v / j)
    return 4.0 * (d / (2.0 * j)) ** (1.0 / 3.0)


def axis(limits: ShaperLimits, k: int) -> np.ndarray:
    """Unit vector (2,) of the planning frame's axis ``k``."""
    f = limits.frame + k * math.pi / 2
    return np.array([math.cos(f), math.sin(f)])


CASES = {
    "v and a reached": (0.6, 1.0, 5.0, 100.0),
    "a only": (0.2, 3.0, 5.0, 100.0),
    "v only (a not reachable)": (0.6, 1.0, 20.0, 100.0),
    "neither": (0.01, 3.0, 20.0, 100.0),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_rest_to_rest_duration_is_the_closed_form(case: str) -> None:
    d, v, a, j = CASES[case]
    lim = ShaperLimits(velocity=v, acceleration=a, jerk=j, bend_max=1.5, frame=0.3)
    shaper = TargetShaper(lim)
    shaper.command(0.25, d * axis(lim, 1))
    assert shaper.duration == pytest.approx(rest_to_rest(d, v, a, j), rel=1e-6)
    assert shaper.arrival == pytest.approx(0.25 + shaper.duration)
    u, ud, _ = shaper(np.array([0.0, 0.25, shaper.arrival, shaper.arrival + 1.0]))
    np.testing.assert_allclose(u[:2], 0.0, atol=1e-12)  # at rest until the command
    np.testing.assert_allclose(u[2:], np.tile(d * axis(lim, 1), (2, 1)), atol=1e-9)
    np.testing.assert_allclose(ud[2:], 0.0, atol=1e-9)


def test_a_diagonal_move_takes_its_longer_axis_time_on_a_straight_line() -> None:
    lim = ShaperLimits(velocity=1.0, acceleration=5.0, jerk=100.0, bend_max=1.5, frame=0.3)
    shaper = TargetShaper(lim)
    goal = 0.5 * axis(lim, 0) - 0.2 * axis(lim, 1)
    shaper.command(0.0, goal)
    assert shaper.duration == pytest.approx(rest_to_rest(0.5, 1.0, 5.0, 100.0), rel=1e-6)
    u, _, _ = shaper(np.linspace(0.0, shaper.duration, 50))
    cross = u[:, 0] * goal[1] - u[:, 1] * goal[0]  # distance from the line, times |goal|
    np.testing.assert_allclose(cross, 0.0, atol=1e-9)


def sampled(shaper: TargetShaper, t: np.ndarray) -> tuple[np.ndarray, ...]:
    """u, u', u'' of the shaper in its planning frame (w = R u), each (n, 2)."""
    c, s = math.cos(shaper.limits.frame), math.sin(shaper.limits.frame)
    R = np.array([[c, s], [-s, c]])
    return tuple(x @ R.T for x in shaper(t))


def test_bounds_hold_through_replans_and_the_state_is_continuous() -> None:
    lim = ShaperLimits(velocity=1.5, acceleration=8.0, jerk=400.0, bend_max=0.8, frame=0.7)
    shaper = TargetShaper(lim)
    rng = np.random.default_rng(7)
    times = np.sort(rng.uniform(0.05, 1.5, 8))
    for tc in times:
        a, g = rng.uniform(0.1, 0.75), rng.uniform(0, 2 * math.pi)
        shaper.command(float(tc), (a * math.cos(g), a * math.sin(g)))
    dt = 1e-4
    t = np.arange(0.0, shaper.arrival + 0.1, dt)
    _, wd, wdd = sampled(shaper, t)
    assert np.abs(wd).max() <= lim.velocity * (1 + 1e-9)
    assert np.abs(wdd).max() <= lim.acceleration * (1 + 1e-9)
    jerk = np.abs(np.diff(wdd, axis=0)) / dt
    assert jerk.max() <= lim.jerk * (1 + 1e-6)
    assert np.hypot(*shaper(t)[0].T).max() <= lim.bend_max + 1e-12
    # across each replan the state matches its own finite differences: no jump
    for tc in times:
        before = sampled(shaper, np.array([tc - 1e-7]))
        after = sampled(shaper, np.array([tc]))
        bounds = (lim.velocity, lim.acceleration, lim.jerk)
        for x0, x1, bound in zip(before, after, bounds, strict=True):
            assert np.abs(x1 - x0).max() <= 2e-7 * bound


def test_a_target_beyond_the_bending_limit_and_a_clamp_are_respected() -> None:
    lim = ShaperLimits(velocity=1.5, acceleration=8.0, jerk=400.0, bend_max=0.5)
    shaper = TargetShaper(lim)
    shaper.command(0.0, (0.9, 0.0))
    np.testing.assert_allclose(shaper.target, (0.5, 0.0))
    clamped = TargetShaper(lim, clamp=lambda u: 0.5 * u)  # a stand-in for the holdable set
    clamped.command(0.0, (0.4, 0.2))
    np.testing.assert_allclose(clamped.target, (0.2, 0.1))
    # a replan at full speed towards the edge in another direction stays inside the disc
    shaper.reset()
    shaper.command(0.0, (0.49, 0.0))
    shaper.command(0.2, (0.0, 0.5))
    u, _, _ = shaper(np.arange(0.0, shaper.arrival + 0.1, 1e-3))
    assert np.hypot(*u.T).max() <= 0.5 + 1e-12


def test_bad_targets_and_limits_name_what_is_wrong() -> None:
    lim = ShaperLimits(velocity=1.0, acceleration=5.0, jerk=100.0)
    shaper = TargetShaper(lim)
    with pytest.raises(ConfigError, match="target"):
        shaper.command(0.0, (math.nan, 0.0))
    shaper.command(0.5, (0.1, 0.0))
    with pytest.raises(ConfigError, match="before the last"):
        shaper.command(0.4, (0.1, 0.0))
    with pytest.raises(ConfigError, match="jerk"):
        ShaperLimits(velocity=1.0, acceleration=5.0, jerk=0.0)
    with pytest.raises(ConfigError, match="margin"):
        shaper_limits(WRIST, StepperConfig(), TendonSpringConfig(), margin=1.5)


def motor_travel(u: np.ndarray, model: WristParams, spring: TendonSpringConfig) -> np.ndarray:
    """Each motor's quasi-static travel (n, N_t) [m] from the CC geometry tendon by tendon:
    the shortening r alpha cos(gamma - phi_i) plus the stretch of the tension that holds the
    bend, kb alpha cos(gamma - phi_i) / (r k_t) (docs/model.md Sections 2.4 and 4.2)."""
    r, kb = model.tendons.radius, model.stiffness
    phi = np.asarray(model.tendons.angles)
    along = u[:, :1] * np.cos(phi) + u[:, 1:] * np.sin(phi)  # alpha cos(gamma - phi_i)
    return along * (r + kb / (r * spring.k_t_n_per_m))


def test_the_derived_bounds_are_the_motors_limits() -> None:
    stepper, spring = StepperConfig(), TendonSpringConfig()
    lim = shaper_limits(WRIST, stepper, spring, margin=1.0, jerk_time=1e-3, braking=1.0)
    v_m = stepper.max_speed_steps_s / stepper.steps_per_metre
    a_m = stepper.max_accel_steps_s2 / stepper.steps_per_metre
    for gamma in (WRIST.tendons.angles[0], WRIST.tendons.angles[0] + 0.4, 0.0):
        shaper = TargetShaper(lim)
        shaper.command(0.0, 0.7 * np.array([math.cos(gamma), math.sin(gamma)]))
        dt = 1e-4
        t = np.arange(0.0, shaper.arrival, dt)
        x = motor_travel(shaper(t)[0], WRIST, spring)
        xd = np.diff(x, axis=0) / dt
        xdd = np.diff(xd, axis=0) / dt
        assert np.abs(xd).max() <= v_m * (1 + 1e-3)
        assert np.abs(xdd).max() <= a_m * (1 + 1e-2)
        if gamma == WRIST.tendons.angles[0]:  # along a tendon: its motor at both limits
            assert np.abs(xd).max() == pytest.approx(v_m, rel=1e-3)
            assert np.abs(xdd).max() == pytest.approx(a_m, rel=2e-2)


def test_the_motors_minimum_is_their_trapezoid() -> None:
    stepper, spring = StepperConfig(), TendonSpringConfig()
    phi0 = WRIST.tendons.angles[0]
    d = 0.6 * np.array([math.cos(phi0), math.sin(phi0)])
    travel = float(motor_travel(d[None, :], WRIST, spring)[0, 0])
    v_m = stepper.max_speed_steps_s / stepper.steps_per_metre
    a_m = stepper.max_accel_steps_s2 / stepper.steps_per_metre
    whole = float(move_duration(travel, v_m, a_m))
    assert motor_minimum_time(WRIST, stepper, spring, d, 1.0) == pytest.approx(whole)
    # the first 10 % of a trapezoid is its accelerating part when it reaches cruise later
    assert motor_minimum_time(WRIST, stepper, spring, d, 0.1) == pytest.approx(
        math.sqrt(2 * 0.1 * travel / a_m)
    )
    # the shaper at the full limits and an abrupt jerk takes no less
    lim = shaper_limits(WRIST, stepper, spring, margin=1.0, jerk_time=1e-4, braking=1.0)
    shaper = TargetShaper(lim)
    shaper.command(0.0, d)
    assert shaper.duration == pytest.approx(whole, rel=1e-3)
    assert shaper.duration >= whole


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_move_brakes_at_its_braking_bound_in_either_direction(sign: float) -> None:
    v, a, b, j, d = 1.0, 8.0, 2.0, 1e6, 0.6
    lim = ShaperLimits(velocity=v, acceleration=a, jerk=j, bend_max=1.5, frame=0.2, braking=b)
    shaper = TargetShaper(lim)
    shaper.command(0.0, sign * d * axis(lim, 0))
    # the trapezoid of acceleration a and deceleration b (the jerk phases vanish with j)
    assert shaper.duration == pytest.approx(d / v + v / (2 * a) + v / (2 * b), rel=1e-4)
    _, wd, wdd = sampled(shaper, np.linspace(0.0, shaper.duration, 2001))
    speeding = wdd[:, 0] * wd[:, 0] > 0
    assert np.abs(wdd[speeding, 0]).max() == pytest.approx(a, rel=1e-6)
    assert np.abs(wdd[~speeding, 0]).max() <= b * (1 + 1e-9)


def test_the_first_motion_bound_is_the_pair_driven_at_full_acceleration() -> None:
    from scipy.integrate import solve_ivp

    from softwrist.control.target_shaper import first_motion_time
    from softwrist.model.dynamics import dynamics_terms

    stepper, spring = StepperConfig(), TendonSpringConfig()
    r, k, kb = WRIST.tendons.radius, spring.k_t_n_per_m, WRIST.stiffness
    M = float(dynamics_terms(np.array([1e-3, 0.0]), np.zeros(2), WRIST).M[0, 0])
    a_m = stepper.max_accel_steps_s2 / stepper.steps_per_metre
    phi0 = WRIST.tendons.angles[0]
    d = 0.6 * np.array([math.cos(phi0), math.sin(phi0)])

    def rhs(t: float, y: np.ndarray) -> list[float]:  # both motors of the pair at a_m
        return [y[1], (r * k * a_m * t * t - (2 * r * r * k + kb) * y[0]) / M]

    sol = solve_ivp(rhs, (0.0, 0.3), [0.0, 0.0], dense_output=True, rtol=1e-10, atol=1e-12)
    t = np.linspace(0.0, 0.3, 30001)
    crossing = t[np.argmax(sol.sol(t)[0] >= 0.06)]
    assert first_motion_time(WRIST, stepper, spring, d, 0.1) == pytest.approx(crossing, abs=2e-5)
    # slower than the wrist without inertia, and undefined past half the mode's period
    assert crossing > motor_minimum_time(WRIST, stepper, spring, d, 0.1)
    assert math.isnan(first_motion_time(WRIST, stepper, spring, d, 1.0))
