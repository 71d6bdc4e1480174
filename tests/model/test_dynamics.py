"""Dynamics against independent truth: kinetic energy by quadrature, Lagrange by finite
differences, M' - 2C skew, energy conservation and dissipation."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from softwrist.model.dynamics import dynamics_terms, energies, forward_dynamics, tip_jacobian
from softwrist.model.kinematics import (
    backbone_points_from_arc,
    rotation_from_curvature,
    tip_position_from_curvature,
)
from softwrist.model.params import PayloadParams, WristParams
from softwrist.model.planar import planar_terms
from softwrist.model.polar import coriolis_matrix_arc, mass_matrix_arc
from softwrist.model.tendons import tendon_lengths_from_curvature

DEFAULT = WristParams()
RICH = replace(
    WristParams(),
    disc_inertia_x=6.1e-7,
    disc_inertia_z=1.2e-6,
    payload=PayloadParams(),
    tendons=replace(WristParams().tendons, angles=(0.1, 2.0, 3.0, 4.4), mass=2e-3),
)
PARAMS = [DEFAULT, RICH]


def kinetic_by_quadrature(p: WristParams, u: np.ndarray, ud: np.ndarray) -> float:
    """1/2 sum m v^2 + 1/2 w^T I w from finite-differenced positions and frames."""
    h = 1e-6
    up, um = u + h * ud, u - h * ud

    def pts(uu: np.ndarray, s: np.ndarray) -> np.ndarray:
        a, g = math.hypot(*uu), math.atan2(uu[1], uu[0])
        return backbone_points_from_arc(a, g, s, p.length)

    x, wq = np.polynomial.legendre.leggauss(40)
    s = 0.5 * p.length * (x + 1)
    v_rod = (pts(up, s) - pts(um, s)) / (2 * h)
    ke = 0.5 * p.rod_mass / p.length * 0.5 * p.length * float(np.sum(wq * np.sum(v_rod**2, -1)))
    sd = np.asarray(p.disc_positions)
    v_disc = (pts(up, sd) - pts(um, sd)) / (2 * h)
    ke += 0.5 * p.disc_mass * float(np.sum(v_disc**2))
    qd = (
        tendon_lengths_from_curvature(*up, p.tendons)
        - tendon_lengths_from_curvature(*um, p.tendons)
    ) / (2 * h)
    ke += 0.5 * p.tendons.mass * float(np.sum(qd**2))

    def omega_body(uu: np.ndarray, frac: float) -> np.ndarray:
        r = rotation_from_curvature(*uu, frac)
        rd = (
            rotation_from_curvature(*(uu + h * ud), frac)
            - rotation_from_curvature(*(uu - h * ud), frac)
        ) / (2 * h)
        w = r.T @ rd
        return np.array([w[2, 1], w[0, 2], w[1, 0]])

    for sj in sd:
        w = omega_body(u, sj / p.length)
        ke += 0.5 * (p.disc_inertia_x * (w[0] ** 2 + w[1] ** 2) + p.disc_inertia_z * w[2] ** 2)
    if p.payload is not None:
        d = p.payload.com_offset

        def com(uu: np.ndarray) -> np.ndarray:
            return (
                tip_position_from_curvature(*uu, p.length) + d * rotation_from_curvature(*uu)[:, 2]
            )

        v = (com(up) - com(um)) / (2 * h)
        w = omega_body(u, 1.0)
        ke += 0.5 * p.payload.mass * float(v @ v)
        ke += 0.5 * (
            p.payload.inertia_x * (w[0] ** 2 + w[1] ** 2) + p.payload.inertia_z * w[2] ** 2
        )
    return ke


@pytest.mark.parametrize("p", PARAMS)
def test_mass_matrix_equals_kinetic_energy_by_quadrature(p: WristParams) -> None:
    rng = np.random.default_rng(11)
    for _ in range(8):
        u = rng.uniform(-1.0, 1.0, 2)
        ud = rng.normal(0, 2, 2)
        m = dynamics_terms(u, ud, p).M
        assert 0.5 * ud @ m @ ud == pytest.approx(kinetic_by_quadrature(p, u, ud), rel=1e-7)


@settings(max_examples=200, deadline=None)
@given(st.floats(-math.pi / 2, math.pi / 2), st.floats(-math.pi, math.pi), st.sampled_from(PARAMS))
def test_mass_matrix_symmetric_positive_definite(a: float, g: float, p: WristParams) -> None:
    m = dynamics_terms([a * math.cos(g), a * math.sin(g)], [0.0, 0.0], p).M
    np.testing.assert_allclose(m, m.T, rtol=0, atol=1e-20)
    assert np.linalg.eigvalsh(m).min() > 0
    if abs(a) > 1e-3:
        mp = mass_matrix_arc([a, g], p)
        np.testing.assert_allclose(mp, mp.T, atol=1e-20)
        assert np.linalg.eigvalsh(mp).min() > 0


@pytest.mark.parametrize("p", PARAMS)
def test_polar_and_cartesian_mass_matrices_agree(p: WristParams) -> None:
    for a, g in ((0.3, 0.2), (1.2, -2.5), (0.01, 3.0)):
        j = np.array([[math.cos(g), -a * math.sin(g)], [math.sin(g), a * math.cos(g)]])
        mu = dynamics_terms([a * math.cos(g), a * math.sin(g)], [0, 0], p).M
        mp = mass_matrix_arc([a, g], p)
        np.testing.assert_allclose(j.T @ mu @ j, mp, rtol=1e-12, atol=1e-14 * np.abs(mp).max())


@pytest.mark.parametrize("p", PARAMS)
def test_coriolis_is_the_lagrangian_by_finite_differences(p: WristParams) -> None:
    """c = M' u' - 1/2 grad(u'^T M u') with the derivatives of M taken numerically."""
    rng = np.random.default_rng(12)
    h = 1e-6

    def mass(u: np.ndarray) -> np.ndarray:
        return dynamics_terms(u, [0, 0], p).M

    for _ in range(6):
        u = rng.uniform(-1, 1, 2)
        ud = rng.normal(0, 3, 2)
        mdot = (mass(u + h * ud) - mass(u - h * ud)) / (2 * h)
        grad = [
            (ud @ mass(u + h * e) @ ud - ud @ mass(u - h * e) @ ud) / (2 * h) for e in np.eye(2)
        ]
        want = mdot @ ud - 0.5 * np.asarray(grad)
        got = dynamics_terms(u, ud, p).coriolis
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-12 * np.abs(want).max())


@pytest.mark.parametrize("p", PARAMS)
def test_mdot_minus_2c_is_skew(p: WristParams) -> None:
    rng = np.random.default_rng(13)
    h = 1e-4
    for _ in range(10):
        q = np.array([rng.uniform(0.05, 1.5), rng.uniform(-3, 3)])
        qd = rng.normal(0, 2, 2)

        def m_at(k: float, q=q, qd=qd) -> np.ndarray:
            return mass_matrix_arc(q + k * h * qd, p)

        # fourth-order central difference of M along the motion
        mdot = (-m_at(2) + 8 * m_at(1) - 8 * m_at(-1) + m_at(-2)) / (12 * h)
        n = mdot - 2 * coriolis_matrix_arc(q, qd, p)
        np.testing.assert_allclose(n + n.T, 0, atol=1e-9 * np.abs(n).max())


def integrate(p: WristParams, x0: np.ndarray, t_end: float) -> object:
    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        return np.concatenate([x[2:], forward_dynamics(x[:2], x[2:], np.zeros(p.tendons.count), p)])

    return solve_ivp(
        rhs, (0, t_end), x0, method="DOP853", rtol=1e-12, atol=1e-14, dense_output=True
    )


def total_energy(p: WristParams, x: np.ndarray) -> float:
    return sum(energies(x[:2], x[2:], p))


@pytest.mark.parametrize(
    "p",
    [DEFAULT, replace(RICH, gravity_on=True, gravity=(1.0, -9.81, -2.0))],
    ids=["default", "hand+gravity"],
)
def test_undamped_unforced_motion_conserves_energy(p: WristParams) -> None:
    # passes through the straight pose (u crosses 0), where polar coordinates are singular
    x0 = np.array([0.4, 0.0, -3.0, 40.0])
    sol = integrate(p, x0, 1.0)
    e0 = total_energy(p, x0)
    drift = max(abs(total_energy(p, sol.sol(t)) / e0 - 1) for t in np.linspace(0, 1, 51))
    assert drift < 1e-8


def test_damped_motion_loses_energy_monotonically() -> None:
    p = replace(DEFAULT, damping_ratio=0.05)
    x0 = np.array([0.5, -0.2, 0.0, 10.0])
    sol = integrate(p, x0, 0.5)
    e = np.array([total_energy(p, sol.sol(t)) for t in np.linspace(0, 0.5, 400)])
    assert np.all(np.diff(e) < 0)
    assert e[-1] < 0.1 * e[0]


def test_planar_reduction_matches_the_2dof_model() -> None:
    for gamma in (0.0, math.pi / 2, 1.0):
        for a in (0.05, 0.6, 1.3):
            t = planar_terms(RICH, a, gamma)
            assert t.M == pytest.approx(mass_matrix_arc([a, gamma], RICH)[0, 0], rel=1e-13)
            h = 1e-6
            dm = (planar_terms(RICH, a + h, gamma).M - planar_terms(RICH, a - h, gamma).M) / (2 * h)
            assert t.C == pytest.approx(0.5 * dm, rel=1e-6)
    # planar ulnar motion of the default wrist: tendons 4 + 5 vs 1 + 2 at r / sqrt(2)
    assert planar_terms(DEFAULT, 0.3).D == pytest.approx(DEFAULT.tendons.radius / math.sqrt(2))


def test_tip_force_generalised_force_is_virtual_work() -> None:
    u = np.array([0.4, -0.3])
    j = tip_jacobian(u, RICH)
    h = 1e-6
    fd = np.column_stack(
        [
            (
                tip_position_from_curvature(*(u + h * e), RICH.length)
                - tip_position_from_curvature(*(u - h * e), RICH.length)
            )
            / (2 * h)
            for e in np.eye(2)
        ]
    )
    np.testing.assert_allclose(j, fd, atol=1e-10)
    np.testing.assert_allclose(
        tip_jacobian([0.0, 0.0], RICH)[:2], RICH.length / 2 * np.eye(2), atol=1e-16
    )


def test_static_equilibrium_under_tension_matches_kb() -> None:
    """r F_net cos(45 deg) = kb alpha for the diagonal layout (docs/model.md 4.2)."""
    p = DEFAULT
    f = np.array([0.0, 0.0, 10.0, 10.0])  # tendons 5 and 4 pull (ulnar)
    q = dynamics_terms([0, 0], [0, 0], p).B @ f
    alpha = q[0] / p.stiffness
    assert alpha == pytest.approx(p.tendons.radius * 20 / math.sqrt(2) / p.stiffness, rel=1e-14)
    acc = forward_dynamics([alpha, 0.0], [0.0, 0.0], f, p)
    np.testing.assert_allclose(acc, 0.0, atol=1e-9)
