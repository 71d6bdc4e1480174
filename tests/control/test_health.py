"""The health gates' pieces against their specification (docs/health.md): the clock's
re-anchoring, the limits' physics, the frame gate's radius."""

from __future__ import annotations

import math

import numpy as np
import pytest

from softwrist.control.command import Frame
from softwrist.control.health import (
    BEND_MAX_RAD,
    Clock,
    Fault,
    FrameGate,
    HealthLimits,
    HealthRecord,
    health_limits,
)
from softwrist.model.compiled import CompiledWrist
from softwrist.model.dynamics import actuation_matrix, dynamics_terms
from softwrist.model.params import PayloadParams, WristParams

TS = 1e-3


def _limits(model: WristParams | None = None) -> HealthLimits:
    p = model or WristParams()
    m0 = float(dynamics_terms(np.zeros(2), np.zeros(2), p).M[0, 0])
    return health_limits(p, actuation_matrix(p), m0, Ts=TS, outer_Ts=0.01, tendon_stiffness=2e3)


def _clock() -> tuple[Clock, HealthRecord]:
    rec = HealthRecord()
    return Clock(_limits(), TS, rec), rec


def test_nominal_times_pass_unchanged() -> None:
    clock, rec = _clock()
    ts = [k * TS for k in range(2000)]
    ts.append(ts[-1] + 0.0113)  # a late tick, within the outer period plus two ticks
    assert [clock.admit(t) for t in ts] == ts
    assert rec.total == 0


def test_a_jump_re_anchors_one_tick_on_and_the_clock_continues() -> None:
    clock, rec = _clock()
    for k in range(10):
        clock.admit(k * TS)
    assert clock.admit(9 * TS + 100.0) == pytest.approx(10 * TS, abs=1e-15)
    assert clock.admit(10 * TS + 100.0) == pytest.approx(11 * TS, abs=1e-12)
    assert rec.counts[Fault.TIME_JUMP] == 1 and rec.total == 1


def test_backward_and_invalid_times_are_refused() -> None:
    clock, rec = _clock()
    for k in range(10):
        clock.admit(k * TS)
    assert clock.admit(math.nan) is None
    assert clock.admit(1e300) is None  # refused without re-anchoring: the next tick is normal
    assert clock.admit(10 * TS) == 10 * TS
    assert clock.admit(5 * TS) is None  # backwards: refused, re-anchored at the last time
    assert clock.admit(6 * TS) == pytest.approx(11 * TS, abs=1e-15)
    assert rec.counts[Fault.TIME_INVALID] == 2 and rec.counts[Fault.TIME_BACKWARDS] == 1


@pytest.mark.parametrize("hand", [False, True])
def test_the_acceleration_bound_covers_the_tendons_at_their_limits(hand: bool) -> None:
    """accel_max is twice the largest acceleration the model reaches with any tensions in
    range at any bend within the range (from rest): sample the bound from the forward
    dynamics, an independent evaluation of the model."""
    p = WristParams(payload=PayloadParams() if hand else None)
    lim = _limits(p)
    cw = CompiledWrist(p)
    b = actuation_matrix(p)
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(400):
        a, g = rng.uniform(0, BEND_MAX_RAD), rng.uniform(0, 2 * math.pi)
        f = rng.choice([0.0, p.tendons.tension_max], size=b.shape[1])
        q = b @ f
        acc = cw.acceleration(a * math.cos(g), a * math.sin(g), 0.0, 0.0, float(q[0]), float(q[1]))
        worst = max(worst, math.hypot(*acc))
    assert worst <= lim.accel_max / 2
    assert worst >= lim.accel_max / 20  # and it is a bound of the right size, not a wall


def test_the_stiffness_band_and_the_travel_range() -> None:
    p = WristParams()
    lim = _limits(p)
    assert p.stiffness + lim.theta_min == pytest.approx(0.25 * p.stiffness)
    assert p.stiffness + lim.theta_max == pytest.approx(4 * p.stiffness)
    # the travel of a tendon at the bend limit towards it, at full tension
    r, fmax = p.tendons.radius, p.tendons.tension_max
    assert lim.travel_max == pytest.approx(r * BEND_MAX_RAD + 2 * fmax / 2e3)


def test_the_frame_gate_rejects_beyond_its_radius_and_reopens_with_age() -> None:
    lim = _limits()
    rec = HealthRecord()
    gate = FrameGate(lim, rec)
    frame = Frame(0.0, np.array([0.1, 0.0]))
    assert gate.check(frame, 0.0, 0.0) and gate.admits(0.5, 0.0)  # the first: no rate gate
    gate.accept(0.0, 0.1)
    h = 1e-3
    radius = lim.frame_radius0 + lim.accel_max * h * h
    assert gate.admits(0.99 * radius, h) and not gate.admits(1.01 * radius, h)
    h_open = math.sqrt((1.01 * radius - lim.frame_radius0) / lim.accel_max)
    assert gate.admits(1.01 * radius, h_open * 1.001)
    assert rec.counts[Fault.FRAME_RATE] == 1
    assert not gate.check(Frame(0.0, np.array([2.0, 0.0])), 0.0, 0.0)
    assert not gate.check(Frame(0.0, np.array([0.0, math.inf])), 0.0, 0.0)
    assert not gate.check(Frame(0.5, np.array([0.0, 0.0])), 0.0, 0.5)
    assert rec.counts[Fault.FRAME_RANGE] == 1 and rec.counts[Fault.FRAME_NONFINITE] == 1
    assert rec.counts[Fault.FRAME_TIME] == 1
