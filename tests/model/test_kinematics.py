"""Kinematics against closed forms, orthonormality and inverse round trips."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from softwrist.model.kinematics import (
    arc_from_curvature,
    arc_from_tip_pose,
    arc_from_tip_position,
    backbone_points_from_arc,
    curvature_from_arc,
    rotation_from_arc,
    tip_pose_from_arc,
    wrap_angle,
)

L = 0.075


def paper_rotation(a: float, g: float) -> np.ndarray:
    """docs/model.md 2.1, with the corrected R32 = -sin g sin a."""
    cg, sg, ca, sa = math.cos(g), math.sin(g), math.cos(a), math.sin(a)
    return np.array(
        [
            [cg**2 * ca + sg**2, sg * cg * (ca - 1), cg * sa],
            [sg * cg * (ca - 1), sg**2 * ca + cg**2, sg * sa],
            [-cg * sa, -sg * sa, ca],
        ]
    )


def rot_z(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def rot_y(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


angles = st.floats(-math.pi / 2, math.pi / 2)
azimuths = st.floats(-4 * math.pi, 4 * math.pi)


@given(angles, azimuths)
def test_rotation_is_the_product_of_elementary_rotations(a: float, g: float) -> None:
    r = rotation_from_arc(a, g)
    np.testing.assert_allclose(r, rot_z(g) @ rot_y(a) @ rot_z(-g), atol=1e-14)
    np.testing.assert_allclose(r, paper_rotation(a, g), atol=1e-14)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-14)


def test_vectorised_over_poses_and_arc_length() -> None:
    rng = np.random.default_rng(1)
    a = rng.uniform(-1, 1, (4, 3))
    g = rng.uniform(-3, 3, (4, 3))
    s = np.linspace(0, L, 7)
    pts = backbone_points_from_arc(a, g, s, L)
    assert pts.shape == (4, 3, 7, 3)
    assert rotation_from_arc(a, g).shape == (4, 3, 3, 3)
    assert tip_pose_from_arc(a, g, L).shape == (4, 3, 4, 4)
    i, j = 2, 1
    ai, gi = a[i, j], g[i, j]
    want = (L / ai) * np.stack(
        [
            (1 - np.cos(ai * s / L)) * math.cos(gi),
            (1 - np.cos(ai * s / L)) * math.sin(gi),
            np.sin(ai * s / L),
        ],
        -1,
    )
    np.testing.assert_allclose(pts[i, j], want, atol=1e-15)


@given(angles, azimuths)
def test_tangent_at_tip_is_third_column_of_r(a: float, g: float) -> None:
    h = 1e-6
    # central difference; the arc formula continues smoothly past s = l
    p = backbone_points_from_arc(a, g, [L - h, L + h], L)
    tangent = (p[1] - p[0]) / (2 * h)
    np.testing.assert_allclose(tangent, rotation_from_arc(a, g)[:, 2], atol=1e-8)


def test_straight_rod_and_quarter_circle() -> None:
    s = np.linspace(0, L, 5)
    np.testing.assert_allclose(
        backbone_points_from_arc(0.0, 1.3, s, L), np.column_stack([0 * s, 0 * s, s]), atol=0
    )
    np.testing.assert_allclose(tip_pose_from_arc(0.0, 0.7, L)[:3, :3], np.eye(3), atol=0)
    # quarter circle of radius rho = 2 L / pi bending towards +x: tip at (rho, 0, rho)
    rho = 2 * L / math.pi
    tip = tip_pose_from_arc(math.pi / 2, 0.0, L)
    np.testing.assert_allclose(tip[:3, 3], [rho, 0, rho], atol=1e-15)
    np.testing.assert_allclose(tip[:3, 2], [1, 0, 0], atol=1e-15)
    # and towards +y (flexion)
    np.testing.assert_allclose(
        tip_pose_from_arc(math.pi / 2, math.pi / 2, L)[:3, 3], [0, rho, rho], atol=1e-15
    )


def test_near_zero_is_smooth() -> None:
    for a in (1e-12, 1e-8, 1e-4):
        p = backbone_points_from_arc(a, 0.0, [L], L)[0]
        np.testing.assert_allclose(p, [L * a / 2, 0, L * (1 - a * a / 6)], rtol=1e-7, atol=1e-20)


def test_inverse_kinematics_round_trip() -> None:
    rng = np.random.default_rng(20261214)
    a = rng.uniform(0, math.pi / 2, 200)
    a[:5] = [0.0, 1e-10, 1e-6, 1e-3, math.pi / 2]
    g = rng.uniform(-math.pi, math.pi, 200)
    g[5:8] = [math.pi - 1e-12, -math.pi + 1e-12, 0.0]
    poses = tip_pose_from_arc(a, g, L)
    a1, g1 = arc_from_tip_pose(poses, L)
    a2, g2 = arc_from_tip_position(poses[:, :3, 3], L)
    for aa, gg in ((a1, g1), (a2, g2)):
        np.testing.assert_allclose(aa, a, atol=1e-9)
        # compare in curvature coordinates: gamma is meaningless at alpha = 0
        np.testing.assert_allclose(
            np.column_stack(curvature_from_arc(aa, gg)),
            np.column_stack(curvature_from_arc(a, g)),
            atol=1e-9,
        )
        big = a > 1e-6
        np.testing.assert_allclose(wrap_angle(gg[big] - g[big]), 0.0, atol=1e-9)


def test_inverse_kinematics_of_a_noisy_pose_is_least_squares() -> None:
    rng = np.random.default_rng(3)
    t = tip_pose_from_arc(0.5, 2.0, L)
    t[:3, 3] += rng.normal(0, 1e-5, 3)
    a, g = arc_from_tip_pose(t, L)
    assert a == pytest.approx(0.5, abs=1e-3)
    assert g == pytest.approx(2.0, abs=1e-3)


@given(st.floats(-10, 10), st.floats(-10, 10))
def test_curvature_round_trip_and_wrap(ux: float, uy: float) -> None:
    a, g = arc_from_curvature(ux, uy)
    assert -math.pi <= g <= math.pi
    x, y = curvature_from_arc(a, g)
    assert x == pytest.approx(ux, abs=1e-12) and y == pytest.approx(uy, abs=1e-12)
    w = wrap_angle(g + 6 * math.pi)
    assert -math.pi <= w < math.pi
    assert math.cos(w) == pytest.approx(math.cos(g), abs=1e-12)
