"""Constant-curvature kinematics of one bending section (docs/model.md Section 2).

The section bends by ``alpha`` (tip tangent angle, rad) in the plane at azimuth ``gamma`` (rad,
from the base x-axis). Equivalently it has the Cartesian curvature coordinates
``(ux, uy) = alpha (cos gamma, sin gamma)``, which have no singularity at the straight pose.
Everything here is written in (ux, uy) with the smooth even functions ``sinc`` and ``cosc`` so
that alpha = 0 needs no special case:

* orientation: ``R = Rot(Z, g) Rot(Y, a) Rot(Z, -g) = exp([w]x)``, rotation vector
  ``w = (-uy, ux, 0)``, so ``R = I + sinc(a) [w]x + cosc(a) [w]x^2`` (Rodrigues);
* backbone point at arc length s (u = s / l, theta = a u):
  ``P(s) = s (u cosc(theta) ux, u cosc(theta) uy, sinc(theta))``, which equals the paper's
  ``(l / a) ((1 - cos theta) cos g, (1 - cos theta) sin g, sin theta)``.

All functions broadcast over leading pose dimensions. Units: m and rad.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from softwrist.model.functions import COSC, SINC

__all__ = [
    "arc_from_curvature",
    "arc_from_tip_pose",
    "arc_from_tip_position",
    "backbone_points_from_arc",
    "curvature_from_arc",
    "rotation_from_arc",
    "rotation_from_curvature",
    "tip_pose_from_arc",
    "tip_pose_from_curvature",
    "tip_position_from_curvature",
    "tip_quaternion_from_curvature",
    "wrap_angle",
]

FloatArray = NDArray[np.float64]


def wrap_angle(angle: ArrayLike) -> FloatArray:
    """Wrap angles to [-pi, pi) [rad], any shape."""
    return np.mod(np.asarray(angle, dtype=float) + np.pi, 2 * np.pi) - np.pi


def curvature_from_arc(alpha: ArrayLike, gamma: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Cartesian curvature coordinates ``(ux, uy) = alpha (cos gamma, sin gamma)`` [rad]."""
    a = np.asarray(alpha, dtype=float)
    g = np.asarray(gamma, dtype=float)
    return a * np.cos(g), a * np.sin(g)


def arc_from_curvature(ux: ArrayLike, uy: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Bending angle ``alpha = |u| >= 0`` and azimuth ``gamma = atan2(uy, ux)`` [rad].

    At the straight pose gamma is undefined; 0 is returned.
    """
    x = np.asarray(ux, dtype=float)
    y = np.asarray(uy, dtype=float)
    return np.hypot(x, y), np.arctan2(y, x)


def _skew_from_curvature(ux: FloatArray, uy: FloatArray) -> FloatArray:
    """[w]x for w = (-uy, ux, 0); shape (..., 3, 3)."""
    z = np.zeros_like(ux)
    return np.stack(
        [np.stack([z, z, ux], -1), np.stack([z, z, uy], -1), np.stack([-ux, -uy, z], -1)], -2
    )


def rotation_from_curvature(ux: ArrayLike, uy: ArrayLike, fraction: ArrayLike = 1.0) -> FloatArray:
    """Frame orientation R at arc fraction u = s / l for curvature (ux, uy).

    Parameters
    ----------
    ux, uy : array_like, shape (...)
        Curvature coordinates of the whole section [rad].
    fraction : array_like, broadcastable with ux
        u = s / l in [0, 1].

    Returns
    -------
    ndarray, shape (..., 3, 3)
        ``R = I + sinc(theta) [w]x + cosc(theta) [w]x^2`` with w = u (-uy, ux, 0), theta = u alpha.
    """
    u = np.asarray(fraction, dtype=float)
    x, y = np.broadcast_arrays(np.asarray(ux, dtype=float) * u, np.asarray(uy, dtype=float) * u)
    theta = np.hypot(x, y)
    w = _skew_from_curvature(x, y)
    eye = np.broadcast_to(np.eye(3), w.shape)
    return eye + SINC(theta)[..., None, None] * w + COSC(theta)[..., None, None] * (w @ w)


def rotation_from_arc(alpha: ArrayLike, gamma: ArrayLike) -> FloatArray:
    """Tip orientation ``R = Rot(Z, gamma) Rot(Y, alpha) Rot(Z, -gamma)``, shape (..., 3, 3).

    Element (3, 2) is ``-sin(gamma) sin(alpha)`` (the paper prints cos alpha: docs/model.md 2.1).
    """
    return rotation_from_curvature(*curvature_from_arc(alpha, gamma))


def tip_position_from_curvature(ux: ArrayLike, uy: ArrayLike, length: float) -> FloatArray:
    """Tip position ``P(l) = l (cosc(a) ux, cosc(a) uy, sinc(a))`` [m], shape (..., 3)."""
    x = np.asarray(ux, dtype=float)
    y = np.asarray(uy, dtype=float)
    x, y = np.broadcast_arrays(x, y)
    a = np.hypot(x, y)
    c = COSC(a)
    return length * np.stack([c * x, c * y, SINC(a)], -1)


def tip_quaternion_from_curvature(ux: ArrayLike, uy: ArrayLike) -> FloatArray:
    """Tip orientation as unit quaternions (x, y, z, w), shape (..., 4).

    The tip frame is the rotation by alpha = |u| about the axis (-uy, ux, 0) / alpha, so
    ``q = (-uy s, ux s, 0, cos(alpha / 2))`` with
    ``s = sin(alpha / 2) / alpha = sinc(alpha / 2) / 2`` (regular at alpha = 0): the same
    rotation as :func:`rotation_from_curvature`.
    """
    x, y = np.broadcast_arrays(np.asarray(ux, dtype=float), np.asarray(uy, dtype=float))
    a = np.hypot(x, y)
    s = 0.5 * SINC(0.5 * a)
    return np.stack([-y * s, x * s, np.zeros_like(a), np.cos(0.5 * a)], -1)


def backbone_points_from_arc(
    alpha: ArrayLike, gamma: ArrayLike, s: ArrayLike, length: float
) -> FloatArray:
    """Backbone points P(s) (docs/model.md 2.2) for poses of shape (...) and arc lengths s (k,).

    Parameters
    ----------
    alpha, gamma : array_like, shape (...)
        Bending angle and bending-plane azimuth [rad].
    s : array_like, shape (k,)
        Arc lengths in [0, length] [m].
    length : float
        Section length l [m].

    Returns
    -------
    ndarray, shape (..., k, 3)
        ``P(s) = s (u cosc(a u) ux, u cosc(a u) uy, sinc(a u))``, u = s / l.
    """
    ux, uy = curvature_from_arc(alpha, gamma)
    sv = np.atleast_1d(np.asarray(s, dtype=float))
    u = sv / length
    x = ux[..., None] * u
    y = uy[..., None] * u
    theta = np.hypot(x, y)
    c = COSC(theta)
    return sv[..., None] * np.stack([c * x, c * y, SINC(theta)], -1)


def tip_pose_from_curvature(ux: ArrayLike, uy: ArrayLike, length: float) -> FloatArray:
    """Homogeneous tip pose T = [[R, P(l)], [0, 1]] for curvature (ux, uy), shape (..., 4, 4)."""
    r = rotation_from_curvature(ux, uy)
    p = tip_position_from_curvature(ux, uy, length)
    t = np.zeros((*r.shape[:-2], 4, 4))
    t[..., :3, :3] = r
    t[..., :3, 3] = p
    t[..., 3, 3] = 1.0
    return t


def tip_pose_from_arc(alpha: ArrayLike, gamma: ArrayLike, length: float) -> FloatArray:
    """Homogeneous tip pose T(alpha, gamma) [m, rad], shape (..., 4, 4)."""
    return tip_pose_from_curvature(*curvature_from_arc(alpha, gamma), length)


def _pose_residual(u: FloatArray, pose: FloatArray, length: float) -> FloatArray:
    t = tip_pose_from_curvature(u[0], u[1], length)
    return np.concatenate([(t[:3, 3] - pose[:3, 3]) / length, (t[:3, :3] - pose[:3, :3]).ravel()])


def _position_residual(u: FloatArray, position: FloatArray, length: float) -> FloatArray:
    return (tip_position_from_curvature(u[0], u[1], length) - position) / length


def _fit(
    residual: Callable[..., FloatArray], guess: FloatArray, target: FloatArray, length: float
) -> FloatArray:
    sol = least_squares(
        residual, guess, args=(target, length), xtol=1e-15, ftol=1e-15, gtol=1e-15, method="lm"
    )
    return np.asarray(sol.x, dtype=float)


def arc_from_tip_pose(pose: ArrayLike, length: float) -> tuple[FloatArray, FloatArray]:
    """Inverse kinematics: the (alpha, gamma) whose tip pose best fits ``pose``.

    A least-squares fit in (ux, uy) of the tip position (scaled by 1 / l) and the nine rotation
    elements, started from the tip tangent ``R e_z = (cos g sin a, sin g sin a, cos a)``.
    Working in (ux, uy) keeps it regular at alpha = 0 and at the gamma wrap-around.

    Parameters
    ----------
    pose : array_like, shape (..., 4, 4)
        Measured tip poses in the base frame [m].
    length : float
        Section length l [m].

    Returns
    -------
    alpha, gamma : ndarray, shape (...)
        alpha >= 0 [rad]; gamma in (-pi, pi] [rad] (0 at the straight pose).
    """
    t = np.asarray(pose, dtype=float)
    flat = t.reshape(-1, 4, 4)
    out = np.empty((flat.shape[0], 2))
    for i, ti in enumerate(flat):
        a0 = np.arctan2(np.hypot(ti[0, 2], ti[1, 2]), ti[2, 2])
        g0 = np.arctan2(ti[1, 2], ti[0, 2])
        out[i] = _fit(_pose_residual, np.array([a0 * np.cos(g0), a0 * np.sin(g0)]), ti, length)
    a, g = arc_from_curvature(out[:, 0], out[:, 1])
    return a.reshape(t.shape[:-2]), g.reshape(t.shape[:-2])


def arc_from_tip_position(position: ArrayLike, length: float) -> tuple[FloatArray, FloatArray]:
    """Inverse kinematics from the tip position alone, shape (..., 3) -> (alpha, gamma) (...).

    The exact inverse of a noise-free position is ``gamma = atan2(y, x)`` and
    ``alpha = 2 atan2(hypot(x, y), z)`` (since |P_xy| / P_z = tan(alpha / 2)); it starts a
    least-squares fit in (ux, uy) that also handles positions off the reachable surface.
    """
    p = np.asarray(position, dtype=float)
    flat = p.reshape(-1, 3)
    out = np.empty((flat.shape[0], 2))
    for i, pi in enumerate(flat):
        a0 = 2 * np.arctan2(np.hypot(pi[0], pi[1]), pi[2])
        g0 = np.arctan2(pi[1], pi[0])
        out[i] = _fit(_position_residual, np.array([a0 * np.cos(g0), a0 * np.sin(g0)]), pi, length)
    a, g = arc_from_curvature(out[:, 0], out[:, 1])
    return a.reshape(p.shape[:-1]), g.reshape(p.shape[:-1])
