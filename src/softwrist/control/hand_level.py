"""Hand level in the world: the bend that keeps the hand's tilt as the forearm turns.

The hand is rigid on the top disc, whose orientation against the socket is the constant-
curvature map R(u) = Exp([phi]x), phi = (-u_y, u_x, 0) (docs/model.md Section 2,
:func:`~softwrist.model.kinematics.rotation_from_curvature`). Gravity is the only world
direction the socket can measure (its accelerometer; no magnetometer), so "level" is a tilt:
the direction of gravity in the hand's frame, a unit vector a (3,). The socket measures gravity
in its own frame, the unit vector b; the hand sees R(u)^T b, so holding the tilt a means

    R(u) a = b,        R(u) = Exp([phi]x),   phi = theta n,   n = (n_x, n_y, 0), |n| = 1.

Two equations (a and b are unit vectors) for two unknowns, solved in closed form
(:func:`level_bend`): a rotation leaves the component along its axis unchanged, n . a = n . b,
so n is perpendicular to a - b and to z,

    n = z x (a - b) / |z x (a - b)|,

and theta is the signed angle from a's part perpendicular to n to b's,

    theta = atan2( n . (a_perp x b_perp), a_perp . b_perp ),   a_perp = a - (n . a) n,

which gives u = (phi_y, -phi_x) = theta (n_y, -n_x). When a - b has no part across z (a = b:
the bend is 0) any n in the plane would do; the straight wrist, or the axis perpendicular to
a's horizontal part, is taken. Yaw about gravity is not observable without a magnetometer, and
not needed: the hand's rotation about the vertical does not tip a cup.

The target tilt (:func:`hand_tilt`) is the tilt the reference pose u_ref gives at the
forearm's orientation when the mode starts, a = R(u_ref)^T b_0; while the forearm keeps that
orientation the level bend is u_ref itself. For a pure forearm pitch theta_f about the
bending axis (palm down, the forearm lifted: base x is the axis) the level bend is the
compensating flexion u_y = u_y,ref + theta_f, up to the pitch's sign convention (tested).

Between measurements the socket's gyro w (base frame) predicts gravity's direction ahead:
gravity is fixed in the world, so in the base frame b' = -w x b and
b(t + tau) = Exp(-[w]x tau) b(t) (:func:`predict_gravity`), the reference preview of the MPC.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from softwrist.model.kinematics import rotation_from_curvature

__all__ = ["hand_tilt", "level_bend", "predict_gravity"]

FloatArray = NDArray[np.float64]
_Z = np.array([0.0, 0.0, 1.0])


def _unit(v: ArrayLike) -> FloatArray:
    x = np.asarray(v, dtype=float)
    n = float(np.linalg.norm(x))
    if not n > 0:
        raise ValueError("a gravity direction must be a nonzero 3-vector")
    return x / n


def hand_tilt(u: ArrayLike, gravity: ArrayLike) -> FloatArray:
    """Gravity's unit direction in the hand's frame, R(u)^T b (3,), at the bend ``u`` (2,)
    [rad] with gravity ``gravity`` (3,) in the socket frame (any magnitude)."""
    uu = np.asarray(u, dtype=float)
    r = rotation_from_curvature(float(uu[0]), float(uu[1]))
    return np.asarray(r.T @ _unit(gravity), dtype=float)


def level_bend(tilt: ArrayLike, gravity: ArrayLike, prior: ArrayLike | None = None) -> FloatArray:
    """The bend u (2,) [rad] with R(u) a = b: the hand keeps the tilt ``tilt`` (a, gravity's
    direction in the hand frame) under the socket's gravity ``gravity`` (b, socket frame;
    both any magnitude). Closed form of the module docstring; where it is ill conditioned
    (:data:`LEVER_MIN`), the least-squares bend near ``prior`` (2,) [rad] (None: straight;
    :func:`_nearest_bend`) when that holds the tilt within :data:`TILT_TOL`."""
    a, b = _unit(tilt), _unit(gravity)
    u, lever = _closed_form(a, b)
    if lever >= LEVER_MIN:
        return u
    p = np.zeros(2) if prior is None else np.asarray(prior, dtype=float)
    near = _nearest_bend(a, b, p)
    r = rotation_from_curvature(float(near[0]), float(near[1]))
    return near if float(np.linalg.norm(r @ a - b)) < TILT_TOL else u


#: The closed form's lever |a_perp| below which its bend is ill conditioned [1]: theta grows
#: as |a - b| / |a_perp|. A tilt with gravity across the hand's axis (a_z = 0, the forearm
#: horizontal) cannot be turned about that axis, which the wrist cannot twist: a reading's
#: noise across it would ask for a large bend.
LEVER_MIN = 0.25
#: The tilt error [rad] a least-squares bend may leave instead of the ill-conditioned exact one.
TILT_TOL = math.radians(0.5)
#: Weight of the bend's distance from the prior in :func:`_nearest_bend` [1/rad].
BEND_WEIGHT = 0.1
_FD = 1e-7  # [rad] the difference step of the least squares' Jacobian


def _closed_form(a: FloatArray, b: FloatArray) -> tuple[FloatArray, float]:
    """The closed form's bend (2,) [rad] for unit a, b and its lever |a_perp| (1: none
    needed)."""
    d = a - b
    axis = np.cross(_Z, d)
    if float(np.linalg.norm(axis)) < 1e-12:
        if float(np.linalg.norm(d)) < 1e-12:
            return np.zeros(2), 1.0
        axis = np.cross(_Z, a)  # a and b differ only in z: turn about a's horizontal normal
        if float(np.linalg.norm(axis)) < 1e-12:
            axis = np.array([1.0, 0.0, 0.0])
    n = axis / float(np.linalg.norm(axis))
    ap, bp = a - float(n @ a) * n, b - float(n @ b) * n
    theta = math.atan2(float(n @ np.cross(ap, bp)), float(ap @ bp))
    return np.array([theta * n[1], -theta * n[0]]), float(np.linalg.norm(ap))


def _nearest_bend(a: FloatArray, b: FloatArray, prior: FloatArray) -> FloatArray:
    """min_u |R(u) a - b|^2 + w^2 |u - prior|^2 (w = :data:`BEND_WEIGHT`) by Gauss-Newton
    from the prior: the tilt error the wrist can remove, without the bend the direction it
    cannot would ask for."""
    u = prior.astype(float, copy=True)
    for _ in range(8):
        pts = u + np.array([[0.0, 0.0], [_FD, 0.0], [0.0, _FD]])
        ra = rotation_from_curvature(pts[:, 0], pts[:, 1]) @ a
        jac = (ra[1:] - ra[0]).T / _FD  # (3, 2)
        res = np.concatenate([ra[0] - b, BEND_WEIGHT * (u - prior)])
        big = np.vstack([jac, BEND_WEIGHT * np.eye(2)])
        step = np.linalg.lstsq(big, -res, rcond=None)[0]
        u = u + step
        if float(np.max(np.abs(step))) < 1e-10:
            break
    return np.asarray(u, dtype=float)


def predict_gravity(gravity: ArrayLike, w: ArrayLike, tau: ArrayLike) -> FloatArray:
    """Gravity in the base frame (n, 3) [m/s^2] ``tau`` (n,) [s] ahead of ``gravity`` (3,), for
    a base turning at the constant rate ``w`` (3,) [rad/s, base frame]:
    Exp(-[w]x tau) b (Rodrigues)."""
    g = np.asarray(gravity, dtype=float)
    om = np.asarray(w, dtype=float)
    taus = np.atleast_1d(np.asarray(tau, dtype=float))
    rate = float(np.linalg.norm(om))
    if rate < 1e-12:
        return np.tile(g, (taus.size, 1))
    k = -om / rate
    ang = rate * taus
    kxg, kg = np.cross(k, g), float(k @ g)
    c, s = np.cos(ang)[:, None], np.sin(ang)[:, None]
    return np.asarray(g * c + kxg * s + np.outer(1 - np.cos(ang), k * kg), dtype=float)
