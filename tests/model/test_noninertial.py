"""The moving base's generalised forces against independent truth: the model's own mass
matrix and gravity (the kinematics behind them), Newton-Euler in the world by finite
differences of world positions and orientations, and the stiff-wrist closed form."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from softwrist.model.dynamics import dynamics_terms, gravity_gradient, sliding_inertia
from softwrist.model.forearm import ForearmMotion, forearm_motion, static_motion
from softwrist.model.noninertial import base_generalised_force, body_frames, mass_points
from softwrist.model.params import PayloadParams, WristParams

RICH = WristParams(payload=PayloadParams(), disc_inertia_x=6.1e-7, disc_inertia_z=1.2e-6)
POSES = [(0.0, 0.0), (1e-6, -2e-6), (0.3, -0.2), (-0.7, 0.9), (1.2, 0.1)]


@pytest.mark.parametrize("u", POSES)
def test_mass_points_and_bodies_rebuild_the_model_mass_matrix(u: tuple[float, float]) -> None:
    """sum m J^T J + sum J_w^T I J_w + sliding = M(u) of the series-based model, and
    sum m J^T g = -grad V(u; g): the kinematics used for the fictitious forces are the
    model's."""
    mp = mass_points(RICH, u)
    inertia, jw, rot = body_frames(RICH, u)
    m = np.einsum("k,kij,kil->jl", mp.m, mp.J, mp.J)
    m += np.einsum("kij,kil,klm->jm", jw, inertia, jw) + sliding_inertia(RICH)
    ref = dynamics_terms(u, (0.0, 0.0), RICH).M
    np.testing.assert_allclose(m, ref, rtol=1e-12, atol=1e-18)
    g = np.array([1.5, -2.0, -9.0])
    np.testing.assert_allclose(
        np.einsum("k,kij,i->j", mp.m, mp.J, g),
        -gravity_gradient(replace(RICH, gravity=tuple(g), gravity_on=True), u),
        rtol=1e-12,
    )
    q = base_generalised_force(RICH, u, (0.0, 0.0), g, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    np.testing.assert_allclose(
        q, -gravity_gradient(replace(RICH, gravity=tuple(g), gravity_on=True), u), rtol=1e-12
    )
    eye = np.broadcast_to(np.eye(3), rot.shape)
    np.testing.assert_allclose(rot @ np.swapaxes(rot, 1, 2), eye, atol=1e-14)


def _u(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A bending trajectory u(t) [rad] and its two derivatives."""
    u = np.array([0.4 * math.sin(3 * t) + 0.1, 0.3 * math.cos(2 * t)])
    ud = np.array([1.2 * math.cos(3 * t), -0.6 * math.sin(2 * t)])
    udd = np.array([-3.6 * math.sin(3 * t), -1.2 * math.cos(2 * t)])
    return u, ud, udd


def _world(fm: ForearmMotion, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The base orientation, the masses' world positions and the bodies' world frames at t."""
    u = _u(t)[0]
    pose = fm.at(t)
    mp = mass_points(RICH, u)
    _, _, rot = body_frames(RICH, u)
    return pose.R, mp.r @ pose.R.T + pose.p, pose.R @ rot


def _vee(m: np.ndarray) -> np.ndarray:
    return np.array([m[..., 2, 1], m[..., 0, 2], m[..., 1, 0]]).T


@pytest.mark.parametrize("name", ["pitch-walking", "pronation", "reach"])
@pytest.mark.parametrize("t", [0.37, 1.91, 2.64])
def test_newton_euler_in_the_world(name: str, t: float) -> None:
    """Along a bending u(t) on a moving base (no gravity), the inertial generalised force
    sum m J^T R^T X'' + sum J_w^T R^T (I_w Omega' + Omega x I_w Omega), with the world
    positions X and orientations differentiated numerically, equals the model's
    (M - sliding) u'' + c minus the base's forces (its effective gravity is -R^T a)."""
    fm = forearm_motion(name)
    h = 1e-4
    (r0, x0, q0), (_, xp, qp), (_, xm, qm) = _world(fm, t), _world(fm, t + h), _world(fm, t - h)
    xdd = (xp - 2 * x0 + xm) / h**2
    _, _, qpp = _world(fm, t + 2 * h)
    _, _, qmm = _world(fm, t - 2 * h)

    def omega(qa: np.ndarray, qb: np.ndarray, qc: np.ndarray) -> np.ndarray:
        """World angular velocities of the bodies at qb from their frames around it."""
        return _vee((qa - qc) / (2 * h) @ np.swapaxes(qb, 1, 2))

    om = omega(qp, q0, qm)
    om_d = (omega(qpp, qp, q0) - omega(q0, qm, qmm)) / (2 * h)
    u, ud, udd = _u(t)
    mp = mass_points(RICH, u)
    inertia, jw, _ = body_frames(RICH, u)
    iw = np.einsum("ij,kjl,ml->kim", r0, inertia, r0)  # world inertia
    torque_w = np.einsum("kij,kj->ki", iw, om_d) + np.cross(om, np.einsum("kij,kj->ki", iw, om))
    q_newton = np.einsum("k,kij,ki->j", mp.m, mp.J, xdd @ r0)
    q_newton += np.einsum("kij,ki->j", jw, torque_w @ r0)
    pose = fm.at(t)
    terms = dynamics_terms(u, ud, RICH)
    m_points = terms.M - sliding_inertia(RICH)
    q_base = base_generalised_force(RICH, u, ud, -pose.R.T @ pose.a, pose.w, pose.wd)
    q_model = m_points @ udd + terms.coriolis - q_base
    np.testing.assert_allclose(q_model, q_newton, rtol=2e-5, atol=1e-7)


def test_fixed_base_without_gravity_gives_nothing() -> None:
    assert np.all(
        base_generalised_force(RICH, (0.3, 0.1), (1.0, -2.0), np.zeros(3), [0] * 3, [0] * 3) == 0
    )


@pytest.mark.parametrize("tilt_deg", [-60.0, -20.0, 0.0, 35.0, 80.0])
def test_stiff_wrist_static_sag_closed_form(tilt_deg: float) -> None:
    """A very stiff wrist (kb = 500 N m/rad) with the hand, the forearm pitched by theta, palm
    down: the sag u_y = g cos(theta) (m_h (l/2 + d) + m3 sum s_j^2 / (2 l) + m_r l / 6) / kb,
    the pendulum-like limit (the generalised moment arm of the hand is l/2 + d: the constant
    curvature tip moves by l a / 2 and the hand's axis turns by a), to first order in the
    sag (about 8e-4 rad)."""
    p = replace(WristParams(payload=PayloadParams()), stiffness=500.0)
    th = math.radians(tilt_deg)
    pose = static_motion(pitch=th).at(0.0)
    g_eff = pose.effective_gravity()
    # the equilibrium kb u = Q(u), by fixed-point iteration
    u = np.zeros(2)
    for _ in range(50):
        u = base_generalised_force(p, u, (0, 0), g_eff, (0, 0, 0), (0, 0, 0)) / p.stiffness
    h = p.payload
    assert h is not None
    arm = h.mass * (p.length / 2 + h.com_offset)
    arm += p.disc_mass * sum(s**2 for s in p.disc_positions) / (2 * p.length)
    arm += p.rod_mass * p.length / 6
    expected = 9.81 * math.cos(th) * arm / p.stiffness
    assert u[0] == pytest.approx(0.0, abs=1e-15)
    assert u[1] == pytest.approx(expected, rel=2e-3, abs=1e-12)


def _loop_form(p: WristParams, u, ud, g, w, wd) -> np.ndarray:  # type: ignore[no-untyped-def]
    """The module docstring's sum, mass by mass and body by body with np.cross."""
    mp = mass_points(p, u)
    inertia, jw, _ = body_frames(p, u)
    g, w, wd, ud = (np.asarray(x, dtype=float) for x in (g, w, wd, ud))
    q = np.zeros(2)
    for m, r, jac in zip(mp.m, mp.r, mp.J, strict=True):
        rd = jac @ ud
        q += m * jac.T @ (g - np.cross(wd, r) - np.cross(w, np.cross(w, r)) - 2 * np.cross(w, rd))
    for ib, jb in zip(inertia, jw, strict=True):
        ob = jb @ ud
        torque = ib @ (wd + np.cross(w, ob)) + np.cross(w, ib @ (w + ob)) + np.cross(ob, ib @ w)
        q -= jb.T @ torque
    return q


@pytest.mark.parametrize("p", [RICH, WristParams(), WristParams(payload=PayloadParams())])
def test_vectorised_force_is_the_loop_form(p: WristParams) -> None:
    """base_generalised_force (all masses and bodies in a few array operations, the series of
    all five functions as one product) equals the per-mass loop of the docstring to rounding,
    from the straight wrist past the series' switch at 1 rad."""
    rng = np.random.default_rng(5)
    for scale in (1e-7, 0.2, 0.8, 1.6):
        u = rng.normal(size=2) * scale
        ud, w, wd = rng.normal(size=2), rng.normal(size=3), rng.normal(size=3)
        g = 9 * rng.normal(size=3)
        want = _loop_form(p, u, ud, g, w, wd)
        got = base_generalised_force(p, u, ud, g, w, wd)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15 * float(np.max(np.abs(want))))
