"""The holdable set against independent truth: the tension zonotope's support function, closed
forms with gravity off, the point-mass potential of a held object, and the issue's figures."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from softwrist.errors import ConfigError
from softwrist.model.dynamics import actuation_matrix, gravity_gradient
from softwrist.model.holdable import (
    BOUNDARY_TOL,
    STANDARD_GRAVITY,
    DemandTable,
    ForcePolygon,
    forearm_gravity,
    holdable_alpha,
    lp_feasibility,
    oriented,
    static_demand,
    tensions_for,
)
from softwrist.model.kinematics import rotation_from_curvature, tip_position_from_curvature
from softwrist.model.params import PayloadParams, WristParams, with_held_object

HAND = WristParams(payload=PayloadParams())
PRE = 2.0


def zonotope_margin(p: WristParams, q: np.ndarray, lo: float) -> float:
    """max over the edge normals n of n.(Q - c) - h(n): <= 0 iff B F = Q has F in [lo, F_max]
    (a 2-D zonotope is the intersection of the slabs normal to its generators)."""
    b = actuation_matrix(p)
    half = 0.5 * (p.tendons.tension_max - lo)
    centre = b @ np.full(b.shape[1], 0.5 * (lo + p.tendons.tension_max))
    worst = -math.inf
    for bi in b.T:
        n = np.array([-bi[1], bi[0]]) / np.linalg.norm(bi)
        reach = half * float(np.sum(np.abs(n @ b)))
        worst = max(worst, abs(float(n @ (q - centre))) - reach)
    return worst


def test_forearm_gravity_directions() -> None:
    g = STANDARD_GRAVITY
    # palm down, forearm horizontal: the hand falls into flexion (+y)
    np.testing.assert_allclose(forearm_gravity(0.0, 0.0), [0.0, g, 0.0], atol=1e-12)
    np.testing.assert_allclose(forearm_gravity(math.pi / 2, 0.3), [0.0, 0.0, -g], atol=1e-12)
    np.testing.assert_allclose(forearm_gravity(-math.pi / 2, 0.0), [0.0, 0.0, g], atol=1e-12)
    np.testing.assert_allclose(forearm_gravity(0.0, math.pi / 2), [g, 0.0, 0.0], atol=1e-12)
    for pitch, roll in ((0.3, -1.2), (-1.0, 2.5)):
        assert np.linalg.norm(forearm_gravity(pitch, roll)) == pytest.approx(g, rel=1e-14)


def test_with_held_object_is_a_point_mass_at_the_hand_centre_of_mass() -> None:
    m = 0.2
    held = with_held_object(HAND, m)
    assert held.payload is not None and HAND.payload is not None
    assert held.payload.mass == pytest.approx(0.6)
    assert held.payload.inertia_x == HAND.payload.inertia_x
    assert held.payload.com_offset == HAND.payload.com_offset
    # the extra gradient equals -m g . dx/du of the point at the hand's centre of mass (by
    # the kinematics and central differences, not the gravity profile)
    p0, p1 = oriented(HAND, 0.4, 0.7), oriented(held, 0.4, 0.7)
    g = np.asarray(p0.gravity)
    d = HAND.payload.com_offset

    def point(u: np.ndarray) -> np.ndarray:
        r = rotation_from_curvature(u[0], u[1])
        return np.asarray(tip_position_from_curvature(u[0], u[1], HAND.length) + d * r[:, 2])

    u, h = np.array([0.3, -0.2]), 1e-6
    grad = [-m * float(g @ (point(u + h * e) - point(u - h * e))) / (2 * h) for e in np.eye(2)]
    np.testing.assert_allclose(
        gravity_gradient(p1, u) - gravity_gradient(p0, u), grad, rtol=1e-7, atol=1e-10
    )


def test_with_held_object_bad_input() -> None:
    with pytest.raises(ConfigError, match="needs the hand"):
        with_held_object(WristParams(), 0.1)
    with pytest.raises(ConfigError, match="held object mass"):
        with_held_object(HAND, -0.1)
    with pytest.raises(ConfigError, match="held object mass"):
        with_held_object(HAND, math.nan)


def test_gravity_off_closed_forms() -> None:
    """No gravity: kb alpha = the tendons' best moment in that direction. Between two tendons
    (ulnar) two pull at 45 deg: 2 (F_max - F_pre) r cos 45; along a tendon (45 deg) one pulls
    fully and the two at right angles cancel: (F_max - F_pre) r."""
    p = WristParams()
    f = lp_feasibility(p, PRE)
    r, kb, span = p.tendons.radius, p.stiffness, p.tendons.tension_max - PRE
    ulnar = 2 * span * r * math.cos(math.pi / 4) / kb
    diagonal = span * r / kb
    assert holdable_alpha(p, 0.0, f) == pytest.approx(ulnar, abs=BOUNDARY_TOL)
    assert holdable_alpha(p, math.pi / 4, f) == pytest.approx(diagonal, abs=BOUNDARY_TOL)


@pytest.mark.parametrize(
    ("mass", "pitch", "roll", "gamma"),
    [(0.0, 0.0, 0.0, 0.0), (0.2, -0.5, 0.0, 1.0), (0.0, 0.6, 1.1, 3.5), (0.5, -1.2, -2.0, 5.0)],
)
def test_boundary_against_the_tension_zonotope(
    mass: float, pitch: float, roll: float, gamma: float
) -> None:
    p = oriented(with_held_object(HAND, mass), pitch, roll)
    a = holdable_alpha(p, gamma, lp_feasibility(p, PRE), step=math.radians(1.0))
    assert 0.0 < a < math.radians(90.0)
    # holdable just inside, not just outside (the support function, not the LP)
    assert zonotope_margin(p, static_demand(p, a - 2 * BOUNDARY_TOL, gamma), PRE) <= 1e-9
    assert zonotope_margin(p, static_demand(p, a + 2 * BOUNDARY_TOL, gamma), PRE) > 0.0
    f = tensions_for(p, a, gamma, PRE)
    assert f is not None
    np.testing.assert_allclose(actuation_matrix(p) @ f, static_demand(p, a, gamma), atol=1e-9)
    assert f.min() >= PRE - 1e-9 and f.max() == pytest.approx(p.tendons.tension_max, abs=0.01)


def test_issue_figures_forearm_horizontal_palm_down() -> None:
    """Issue 22: palm down, forearm horizontal, the largest ulnar bend is about 30 deg (the
    35 deg target is out of reach); with a 0.2 kg object about 9-15 deg over -30..+15 deg of
    pitch."""
    p = oriented(HAND, 0.0, 0.0)
    ulnar = math.degrees(holdable_alpha(p, 0.0, lp_feasibility(p, PRE)))
    assert 28.0 < ulnar < 32.0
    assert tensions_for(p, math.radians(35.0), 0.0, PRE) is None
    held = with_held_object(HAND, 0.2)
    bends = []
    for pitch in (-30.0, -15.0, 0.0, 15.0):
        po = oriented(held, math.radians(pitch), 0.0)
        bends.append(math.degrees(holdable_alpha(po, 0.0, lp_feasibility(po, PRE))))
    assert 8.0 < min(bends) and max(bends) < 15.5


def test_straight_wrist_that_cannot_be_held_has_no_range() -> None:
    heavy = oriented(replace(HAND, payload=PayloadParams(mass=3.0)), 0.0, 0.0)
    assert holdable_alpha(heavy, 0.0, lp_feasibility(heavy, PRE)) == 0.0


def test_bad_pretension_and_step() -> None:
    with pytest.raises(ConfigError, match="pretension"):
        lp_feasibility(HAND, 31.0)
    with pytest.raises(ConfigError, match="step"):
        holdable_alpha(HAND, 0.0, lp_feasibility(HAND, PRE), step=0.0)


def test_force_polygon_answers_the_lp() -> None:
    """The polygon's margin has the LP's answer on random forces, reduced limits and held
    masses (forces within 1e-9 N m of an edge left out), and it is the slab form's."""
    rng = np.random.default_rng(7)
    for trial in range(4):
        t = HAND.tendons
        p = replace(HAND, tendons=replace(t, tension_max=t.tension_max - 2.0 * trial))
        poly, lp = ForcePolygon(p, PRE), lp_feasibility(p, PRE)
        qs = rng.normal(scale=0.5, size=(150, 2))
        margins = poly.margin(qs)
        np.testing.assert_allclose(margins, [-zonotope_margin(p, q, PRE) for q in qs], atol=1e-12)
        for q, m in zip(qs, margins, strict=True):
            if abs(m) > 1e-9:
                assert (m > 0) == (lp(q) is not None), (trial, q, m)
                assert (poly(q) is not None) == (m > 0)
    with pytest.raises(ConfigError, match="pretension"):
        ForcePolygon(HAND, 31.0)


def test_demand_table_is_the_static_demand() -> None:
    """At the nodes the table is static_demand to rounding; between them within 1e-6 N m
    (linear interpolation of the smooth gravity profile, 0.25 deg apart)."""
    rng = np.random.default_rng(8)
    table = DemandTable(with_held_object(HAND, 0.3))
    for _ in range(20):
        po = oriented(with_held_object(HAND, 0.3), rng.uniform(-1.5, 1.5), rng.uniform(-3, 3))
        g, gamma = np.asarray(po.gravity), rng.uniform(-math.pi, math.pi)
        k = int(rng.integers(0, table.alpha.size))
        node = float(table.alpha[k])
        np.testing.assert_allclose(table.demand(node, gamma, g), static_demand(po, node, gamma),
                                   rtol=1e-12, atol=1e-15)  # fmt: skip
        a = rng.uniform(0.0, math.pi / 2)
        np.testing.assert_allclose(table.demand(a, gamma, g), static_demand(po, a, gamma),
                                   atol=1e-6)  # fmt: skip
    both = table.demand(np.array([[0.1, 0.2]]), np.array([[0.3], [1.0]]), g)
    assert both.shape == (2, 2, 2)
