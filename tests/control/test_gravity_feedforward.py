"""The gravity feed-forward against closed forms and the mass points of the moving-base model,
and the level bend of the hand against the model's rotation map."""

from __future__ import annotations

import math

import numpy as np
import pytest

from softwrist.control.gravity_feedforward import GravityFeedforward
from softwrist.control.hand_level import hand_tilt, level_bend, predict_gravity
from softwrist.errors import ConfigError
from softwrist.model.forearm import static_motion
from softwrist.model.holdable import forearm_gravity
from softwrist.model.kinematics import rotation_from_curvature
from softwrist.model.noninertial import mass_points
from softwrist.model.params import PayloadParams, WristParams, with_held_object

HAND = WristParams(payload=PayloadParams())
G = 9.81


def lever_closed_form(p: WristParams) -> float:
    """The generalised lever sum m_k arm_k [kg m] of the straight wrist for gravity across it:
    the hand m_h (l/2 + d), the discs m3 s_j^2 / (2 l), the rod m_r l / 6 (docs/model.md 12.4)."""
    el = p.length
    assert p.payload is not None
    hand = p.payload.mass * (el / 2 + p.payload.com_offset)
    discs = p.disc_mass * sum(s * s for s in p.disc_positions) / (2 * el)
    return hand + discs + p.rod_mass * el / 6


@pytest.mark.parametrize("held", [0.0, 0.2])
def test_straight_wrist_torque_is_m_g_times_the_lever_arm(held: float) -> None:
    ff = GravityFeedforward(HAND, held_mass=held)
    ff.measure(forearm_gravity(0.0, 0.0))  # forearm horizontal, palm down: +g along y
    q = ff.torque(np.zeros(2))
    lever = lever_closed_form(with_held_object(HAND, held))
    assert q[0] == pytest.approx(0.0, abs=1e-12)
    assert q[1] == pytest.approx(-G * lever, rel=1e-9)
    # the hand alone: m g (l/2 + d), the held object's share exact
    if held:
        ff0 = GravityFeedforward(HAND)
        ff0.measure(forearm_gravity(0.0, 0.0))
        extra = q[1] - ff0.torque(np.zeros(2))[1]
        assert extra == pytest.approx(-G * held * (HAND.length / 2 + 0.05), rel=1e-9)


@pytest.mark.parametrize("u", [(0.3, -0.2), (-0.5, 0.4), (0.0, 0.9)])
def test_bent_wrist_torque_is_the_mass_points_sum(u: tuple[float, float]) -> None:
    """-grad V = sum m_k J_k^T g at any bend and gravity (the moving-base model's masses)."""
    g = forearm_gravity(math.radians(-35.0), math.radians(50.0))
    ff = GravityFeedforward(HAND, held_mass=0.3)
    ff.measure(g)
    mp = mass_points(with_held_object(HAND, 0.3), np.asarray(u))
    second = -np.einsum("k,kij,i->j", mp.m, mp.J, g)
    np.testing.assert_allclose(ff.torque(np.asarray(u)), second, rtol=1e-9, atol=1e-12)


def test_bad_measurements_are_one_line_errors() -> None:
    ff = GravityFeedforward(HAND)
    for bad in ([0.0, 1.0], [math.nan, 0, 0], [0, 0, 100.0]):
        with pytest.raises(ConfigError, match="measured gravity"):
            ff.measure(bad)
    with pytest.raises(ConfigError, match="held mass"):
        ff.measure([0.0, 0.0, -G], held_mass=50.0)
    assert np.all(ff.torque(np.array([0.2, 0.1])) == 0.0)  # nothing measured yet: no torque


def test_level_bend_keeps_the_hand_tilt() -> None:
    """R(u) a = b with the model's own rotation map, for tilts and gravities all round."""
    rng = np.random.default_rng(3)
    for _ in range(50):
        u0 = rng.uniform(-0.8, 0.8, 2)
        b0 = forearm_gravity(*rng.uniform(-1.2, 1.2, 2))
        a = hand_tilt(u0, b0)
        b = forearm_gravity(*rng.uniform(-1.2, 1.2, 2))
        u = level_bend(a, b)
        r = rotation_from_curvature(float(u[0]), float(u[1]))
        if math.hypot(*u) < math.pi * 0.95:
            np.testing.assert_allclose(r @ a, b / np.linalg.norm(b), atol=1e-9)
    assert np.all(level_bend(hand_tilt(u0, b0), b0) == pytest.approx(u0, abs=1e-9))


@pytest.mark.parametrize("pitch_deg", [-30.0, 10.0, 30.0])
def test_level_bend_of_a_forearm_pitch_is_the_compensating_flexion(pitch_deg: float) -> None:
    """Palm down, the forearm lifted by theta: the straight hand stays level at u_y = theta
    (the hand's axis then points along the world's horizontal)."""
    th = math.radians(pitch_deg)
    a = hand_tilt(np.zeros(2), forearm_gravity(0.0, 0.0))
    u = level_bend(a, forearm_gravity(th, 0.0))
    assert u[0] == pytest.approx(0.0, abs=1e-12)
    assert u[1] == pytest.approx(th, abs=1e-12)
    rw = static_motion(pitch=th).at(0.0).R @ rotation_from_curvature(float(u[0]), float(u[1]))
    assert (rw @ [0.0, 0.0, 1.0])[2] == pytest.approx(0.0, abs=1e-12)  # hand axis horizontal


def test_predicted_gravity_turns_against_the_base() -> None:
    """b' = -w x b, to first order, and the exact turn of a constant rate."""
    b = forearm_gravity(0.2, 0.3)
    w = np.array([0.4, -1.1, 0.7])
    tau = np.array([1e-6, 0.15])
    p = predict_gravity(b, w, tau)
    np.testing.assert_allclose((p[0] - b) / tau[0], -np.cross(w, b), rtol=1e-5)
    assert np.linalg.norm(p[1]) == pytest.approx(np.linalg.norm(b), rel=1e-12)


def test_a_turning_socket_adds_the_frames_forces() -> None:
    """With the socket's rate and its derivative the feed-forward is minus the moving base's
    generalised force (docs/model.md 12.2, checked against Newton-Euler in the world by
    tests/model/test_noninertial.py); it differs from the gravity gradient by the frame's
    forces, which vanish with the rate."""
    from softwrist.model.noninertial import base_generalised_force

    g = forearm_gravity(0.3, 0.0)
    w, wd = np.array([2.0, 0.1, -0.3]), np.array([9.0, 0.0, 1.0])
    u, ud = np.array([0.2, 0.25]), np.array([0.5, -1.0])
    ff = GravityFeedforward(HAND, held_mass=0.2)
    ff.measure(g, rate=w, rate_dot=wd)
    want = -base_generalised_force(with_held_object(HAND, 0.2), u, ud, g, w, wd)
    np.testing.assert_allclose(ff.torque(u, ud), want, rtol=1e-12)
    ff.measure(g)
    still = ff.torque(u, ud)
    ff.measure(g, rate=np.zeros(3), rate_dot=np.zeros(3))
    np.testing.assert_allclose(still, ff.torque(u, ud), rtol=1e-12)
    zero_rate = -base_generalised_force(with_held_object(HAND, 0.2), u, ud, g, 0 * w, 0 * wd)
    np.testing.assert_allclose(still, zero_rate, rtol=1e-9)  # the two evaluations of grad V
    assert float(np.linalg.norm(want - still)) > 0.05 * float(np.linalg.norm(still))


def test_torque_ahead_is_at_the_gravity_of_the_turned_socket() -> None:
    """``ahead`` tau: the feed-forward at the gravity a socket turning at w sees tau later,
    the world's gravity in the base frame turned by the matrix exponential exp(-[w]x tau)
    (scipy's expm, not Rodrigues); at rest, or tau 0, the present gravity."""
    from scipy.linalg import expm

    g = forearm_gravity(0.4, -0.2)
    w, wd = np.array([0.3, -1.6, 0.2]), np.array([1.0, 4.0, 0.0])
    u, ud, tau = np.array([0.1, 0.35]), np.array([0.2, -0.4]), 0.03
    ff = GravityFeedforward(HAND, held_mass=0.2)
    ff.measure(g, rate=w, rate_dot=wd)
    turned = expm(-np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]) * tau) @ g
    later = GravityFeedforward(HAND, held_mass=0.2)
    later.measure(turned, rate=w, rate_dot=wd)
    np.testing.assert_allclose(ff.torque(u, ud, tau), later.torque(u, ud), rtol=1e-10)
    assert not np.allclose(ff.torque(u, ud, tau), ff.torque(u, ud), rtol=1e-3)
    np.testing.assert_allclose(ff.torque(u, ud, 0.0), ff.torque(u, ud), rtol=0)
    ff.measure(g)
    np.testing.assert_allclose(ff.torque(u, ud, tau), ff.torque(u, ud), rtol=0)
