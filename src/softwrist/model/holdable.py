"""The holdable set: the bends the tendons can hold against the springs and gravity.

At a static pose u = alpha (cos gamma, sin gamma) [rad] the tendons must supply the generalised
force of the springs and of gravity (docs/model.md Section 5 with u' = u'' = 0):

    B F = Q(u) = kb u + grad V(u),      F_pre <= F_i <= F_max,

with B the actuation map, V the potential of gravity (the hand and any held object included)
for the gravity vector of the forearm's orientation (:func:`forearm_gravity`), F_pre the
pretension that keeps every tendon taut and F_max the tendon limit. A pose is *holdable* when
this small linear programme is feasible (:func:`tensions_for`, HiGHS through SciPy); the
holdable bend in direction gamma is the largest alpha reached from the straight wrist through
holdable poses only (:func:`holdable_alpha`: a scan in steps, then bisection of the first
unholdable step).

The forces the box of tensions reaches, {B F : F_pre <= F_i <= F_max}, are a zonotope in the
plane, a centrally symmetric polygon whose edges are parallel to the columns b_i of B. With n_i
the unit normal of b_i, c = B (F_pre + F_max) / 2 its centre and h_i = sum_j |n_i . b_j|
(F_max - F_pre) / 2 its half-width across n_i, the LP is feasible exactly when

    |n_i . (Q - c)| <= h_i  for every i

(:class:`ForcePolygon`: the same answer as the LP, without solving one). :class:`DemandTable`
tabulates the gravity profile of the static demand over the bend, for many poses at once.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import linprog

from softwrist.model.dynamics import actuation_matrix, gravity_gradient
from softwrist.model.forearm import GRAVITY_WORLD, rest_orientation
from softwrist.model.inertia import gravity_profile
from softwrist.model.params import WristParams, check_range

__all__ = [
    "STANDARD_GRAVITY",
    "DemandTable",
    "ForcePolygon",
    "forearm_gravity",
    "holdable_alpha",
    "lp_feasibility",
    "oriented",
    "static_demand",
    "tensions_for",
]

FloatArray = NDArray[np.float64]
#: The magnitude of gravity [m/s^2] (model.forearm.GRAVITY_WORLD).
STANDARD_GRAVITY = -GRAVITY_WORLD[2]
#: Bisection of the boundary stops at this width [rad] (0.006 deg).
BOUNDARY_TOL = 1e-4
#: Node spacing of :class:`DemandTable` [rad] (0.25 deg).
TABLE_STEP = math.radians(0.25)


def forearm_gravity(pitch: float, roll: float, g: float = STANDARD_GRAVITY) -> FloatArray:
    """Gravity in the wrist's base frame [m/s^2], shape (3,), for a forearm held still.

    The orientation is :func:`~softwrist.model.forearm.rest_orientation`'s: ``pitch`` [rad]
    is the forearm axis (the base z axis, towards the hand) above the horizontal (+90 deg
    points the hand up: gravity along -z; -90 deg lets it hang: +z) and ``roll`` [rad] the
    turn about the forearm axis from palm down, where the hand falls into flexion (+y); a
    quarter turn makes gravity pull towards ulnar (+x)::

        g_base = R0(pitch, roll)^T (0, 0, -g)
               = g (cos(pitch) sin(roll), cos(pitch) cos(roll), -sin(pitch))
    """
    r0 = rest_orientation(pitch, roll)
    return np.asarray(r0.T @ np.array([0.0, 0.0, -g]), dtype=float)


def oriented(p: WristParams, pitch: float, roll: float) -> WristParams:
    """``p`` with gravity on, pointing as the forearm orientation (pitch, roll) [rad] gives."""
    g = forearm_gravity(pitch, roll)
    return replace(p, gravity=(float(g[0]), float(g[1]), float(g[2])), gravity_on=True)


def static_demand(p: WristParams, alpha: float, gamma: float) -> FloatArray:
    """Q = kb u + grad V(u) [N m], shape (2,): the generalised force the tendons must supply to
    hold u = alpha (cos gamma, sin gamma) at rest (``alpha``, ``gamma`` in rad)."""
    u = alpha * np.array([math.cos(gamma), math.sin(gamma)])
    return np.asarray(p.stiffness * u + gravity_gradient(p, u), dtype=float)


def lp_feasibility(p: WristParams, pretension: float) -> Callable[[FloatArray], FloatArray | None]:
    """A test of Q (2,) [N m]: tensions F (N_t,) [N] with B F = Q within [F_pre, F_max] of
    least total tension, or None if there are none (the LP of the module docstring)."""
    t = p.tendons
    check_range("pretension", pretension, t.tension_min, t.tension_max, unit="N")
    b = actuation_matrix(p)
    cost = np.ones(t.count)
    bounds = [(pretension, t.tension_max)] * t.count

    def feasible(q: FloatArray) -> FloatArray | None:
        res = linprog(cost, A_eq=b, b_eq=np.asarray(q, dtype=float), bounds=bounds,
                      method="highs")  # fmt: skip
        return np.asarray(res.x, dtype=float) if res.status == 0 else None

    return feasible


class ForcePolygon:
    """The generalised forces Q (2,) [N m] that tensions within [F_pre, F_max] reach, B F, as a
    polygon (module docstring): the LP of :func:`lp_feasibility` answered in closed form.

    Parameters
    ----------
    p : WristParams
        The wrist (its tendons' ``tension_max`` is F_max).
    pretension : float
        F_pre [N].

    Attributes
    ----------
    center : ndarray, shape (2,)
        c [N m].
    normals : ndarray, shape (N_t, 2)
        The unit normals n_i of the columns of B.
    half : ndarray, shape (N_t,)
        The half-widths h_i [N m].
    """

    #: A margin this far below zero [N m] still counts as holdable (rounding on the boundary).
    TOL = 1e-12

    def __init__(self, p: WristParams, pretension: float) -> None:
        t = p.tendons
        check_range("pretension", pretension, t.tension_min, t.tension_max, unit="N")
        b = actuation_matrix(p)
        normals = np.column_stack([-b[1], b[0]])
        self.normals = normals / np.linalg.norm(normals, axis=1)[:, None]
        self.center = b.sum(axis=1) * 0.5 * (pretension + t.tension_max)
        self.half = np.abs(self.normals @ b).sum(axis=1) * 0.5 * (t.tension_max - pretension)

    def margin(self, q: ArrayLike) -> FloatArray:
        """min_i (h_i - |n_i . (Q - c)|) [N m] for forces ``q`` (..., 2): >= 0 inside, the
        distance to the nearest edge's line; shape (...)."""
        d = (np.asarray(q, dtype=float) - self.center) @ self.normals.T
        return np.asarray(np.min(self.half - np.abs(d), axis=-1), dtype=float)

    def __call__(self, q: FloatArray) -> float | None:
        """The margin of one force Q (2,) [N m], or None outside (a ``feasible`` test for
        :func:`holdable_alpha`, like :func:`lp_feasibility`'s)."""
        m = float(self.margin(q))
        return m if m >= -self.TOL else None


class DemandTable:
    """The static demand Q of :func:`static_demand` for many poses and any gravity at once.

    The gravity potential's profile (:func:`~softwrist.model.inertia.gravity_profile`: its
    h, dh/a and dz/a, functions of the bend alone, the wrist's masses fixed) is evaluated at
    nodes over [0, pi/2] every ``step`` and interpolated linearly between them; then, for
    gravity g = (g_xy, g_z) and u = alpha (cos gamma, sin gamma),
    Q = kb u - (h g_xy + (dh/a (g_xy . u) + g_z dz/a) u), the model's gravity gradient
    (:func:`~softwrist.model.dynamics.gravity_gradient`). At the nodes it is
    :func:`static_demand` to rounding; between them the profile's curvature over a step
    (below 1e-5 of Q at 0.25 deg) is the error.

    Parameters
    ----------
    p : WristParams
        The wrist (its ``gravity`` is not used).
    step : float
        Node spacing [rad].
    """

    def __init__(self, p: WristParams, step: float = TABLE_STEP) -> None:
        check_range("demand table step", step, 0.0, 0.5, low_open=True, unit="rad")
        n = max(math.ceil(math.pi / 2 / step - 1e-9), 1)
        self.alpha = np.linspace(0.0, math.pi / 2, n + 1)
        prof = [gravity_profile(p, float(a)) for a in self.alpha]
        self._h = np.array([g.h for g in prof])
        self._dh = np.array([g.dh_over_a for g in prof])
        self._dz = np.array([g.dz_over_a for g in prof])
        self.stiffness = p.stiffness

    def demand(self, alpha: ArrayLike, gamma: ArrayLike, gravity: ArrayLike) -> FloatArray:
        """Q [N m], shape (..., 2), at bends ``alpha`` [rad] in [0, pi/2] and directions
        ``gamma`` [rad] (broadcast together to (...)) under ``gravity`` (3,) [m/s^2]."""
        a, gm = np.broadcast_arrays(np.asarray(alpha, dtype=float), np.asarray(gamma, float))
        h = np.interp(a, self.alpha, self._h)
        dh = np.interp(a, self.alpha, self._dh)
        dz = np.interp(a, self.alpha, self._dz)
        g = np.asarray(gravity, dtype=float)
        ux, uy = a * np.cos(gm), a * np.sin(gm)
        k = dh * (g[0] * ux + g[1] * uy) + g[2] * dz
        kb = self.stiffness
        return np.stack([kb * ux - (h * g[0] + k * ux), kb * uy - (h * g[1] + k * uy)], axis=-1)


def tensions_for(
    p: WristParams, alpha: float, gamma: float, pretension: float
) -> FloatArray | None:
    """The least total tendon tensions (N_t,) [N] that hold (alpha, gamma) [rad] statically
    within [pretension, tension_max], or None where no tensions can (:func:`lp_feasibility`)."""
    return lp_feasibility(p, pretension)(static_demand(p, alpha, gamma))


def holdable_alpha(
    p: WristParams,
    gamma: float,
    feasible: Callable[[FloatArray], object | None],
    step: float = math.radians(1.0),
    alpha_max: float = math.radians(90.0),
) -> float:
    """The largest bend alpha [rad] in direction ``gamma`` [rad] reached from the straight wrist
    through holdable poses: scanned in ``step`` [rad] up to ``alpha_max`` [rad], the first
    unholdable step bisected to :data:`BOUNDARY_TOL`. ``feasible(Q)`` returns None for an
    unreachable generalised force Q (:func:`lp_feasibility`, or the allocator's test).

    Returns
    -------
    float
        In [0, alpha_max]; 0 where even the straight wrist cannot be held; alpha_max where the
        whole range can.
    """
    check_range("holdable step", step, 0.0, 0.5, low_open=True, unit="rad")
    check_range("holdable alpha_max", alpha_max, 0.0, math.pi / 2, low_open=True, unit="rad")

    def ok(a: float) -> bool:
        return feasible(static_demand(p, a, gamma)) is not None

    if not ok(0.0):
        return 0.0
    n = max(math.ceil(alpha_max / step - 1e-9), 1)
    good = 0.0
    for k in range(1, n + 1):
        a = min(k * step, alpha_max)
        if not ok(a):
            bad = a
            while bad - good > BOUNDARY_TOL:
                mid = 0.5 * (good + bad)
                good, bad = (mid, bad) if ok(mid) else (good, mid)
            return good
        good = a
    return good
