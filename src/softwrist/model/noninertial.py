"""The wrist on a moving base: the generalised forces of a non-inertial base frame.

In the base frame, which rotates at w (3,) [rad/s] with w' and whose origin accelerates at a,
a point mass m at r(u) with velocity r' = J u' (J = dr/du, (3, 2)) obeys Newton's law with the
effective gravity g_e = R^T (g - a) and the fictitious forces of the frame's rotation; a rigid
body of inertia I (base frame) turning at omega = J_w u' relative to the base adds the
fictitious torques of the same rotation. Their virtual power gives (docs/model.md Section 12)

    Q = sum_k m_k J_k^T ( g_e - w' x r_k - w x (w x r_k) - 2 w x J_k u' )
        - sum_b J_wb^T ( I_b (w' + w x omega_b) + w x I_b (w + omega_b) + omega_b x I_b w ),

(Euler, centrifugal and Coriolis forces on the masses; the same on the bodies' inertia; the
gravity term is :func:`~softwrist.model.dynamics.gravity_gradient`'s -grad V with g_e, summed
over the same masses). The
masses are the backbone and the tendons' transverse mass (uniform along the arc: Gauss-
Legendre nodes), the discs at s_j and the hand's centre of mass at P(l) + d R(l) e_z; the bodies
are the discs (inertia Ix, Iz in the frame R(s_j)) and the hand. At w = w' = 0 and g_e = 0,
Q = 0 exactly: a fixed base's equations are the model's own.

The model's kinematics give r and J (:mod:`softwrist.model.kinematics`): at arc fraction
f = s / l with v = f u, theta = |v|,

    r = s (cosc(theta) v, sinc(theta)),
    J = f s [[cosc I + (cosc'/theta) v v^T], [(sinc'/theta) v^T]];

the frame is R = exp([phi]x), phi = (-v_y, v_x, 0), whose angular velocity is
J_l(phi) phi' with the left Jacobian J_l = I + cosc(theta) [phi]x + e1(theta) [phi]x^2
(e1 = (theta - sin theta) / theta^3), so J_w = f J_l(phi) S, S (ux', uy') = (-uy', ux', 0).
The tendons' axial sliding (mass m2 each, sliding along their own paths) is left out.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from softwrist.model.functions import COSC, E1, SERIES_SWITCH, SINC
from softwrist.model.params import WristParams

__all__ = ["MassPoints", "base_generalised_force", "body_frames", "mass_points"]

FloatArray = NDArray[np.float64]
#: Gauss-Legendre nodes along the backbone for its distributed mass.
ROD_NODES = 8
_S = np.array([[0.0, -1.0], [1.0, 0.0], [0.0, 0.0]])


def _cross_matrix(v: FloatArray) -> FloatArray:
    """[v]x of one vector v (3,): shape (3, 3)."""
    x, y, z = float(v[0]), float(v[1]), float(v[2])
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _cross_rows(a: FloatArray, b: FloatArray) -> FloatArray:
    """a x b row by row for a, b of shape (k, 3)."""
    return np.column_stack(
        [
            a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1],
            a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
            a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0],
        ]
    )


class MassPoints:
    """The point masses of the wrist at one bending.

    Attributes
    ----------
    m : ndarray, shape (k,)
        Masses [kg].
    r : ndarray, shape (k, 3)
        Positions in the base frame [m].
    J : ndarray, shape (k, 3, 2)
        dr/du [m / rad].
    """

    def __init__(self, m: FloatArray, r: FloatArray, jac: FloatArray) -> None:
        self.m, self.r, self.J = m, r, jac


class _Layout:
    """What of the wrist's mass layout does not depend on the bending (one per wrist).

    Attributes: arc lengths ``s`` (k,) [m] of the rod's nodes, the discs and the tip, their
    arc fractions ``f`` and ``fs`` = f s [m], the masses ``m`` (k,) [kg] (the tip's the
    hand's: it sits at the hand's centre of mass), the bodies' rows into s and their
    principal inertia ``diag`` (nb, 3) [kg m^2], the tip's row and the hand's offset [m]
    (None: no hand); ``coef`` (N, 5) stacks the Taylor coefficients of cosc, sinc, cosc'/x,
    sinc'/x and e1, for all five series as one product with the powers of x^2
    (:meth:`functions`).
    """

    def __init__(self, p: WristParams) -> None:
        x, wq = np.polynomial.legendre.leggauss(ROD_NODES)
        discs = np.asarray(p.disc_positions, dtype=float)
        self.s = np.concatenate([0.5 * p.length * (x + 1.0), discs, [p.length]])
        self.f = self.s / p.length
        self.fs = self.f * self.s
        m = np.concatenate([0.5 * wq * p.rod_mass, np.full(discs.size, p.disc_mass), [0.0]])
        rows: list[int] = []
        diag: list[tuple[float, float, float]] = []
        if p.disc_inertia_x or p.disc_inertia_z:
            rows += list(range(ROD_NODES, ROD_NODES + discs.size))
            diag += [(p.disc_inertia_x, p.disc_inertia_x, p.disc_inertia_z)] * discs.size
        self.tip = self.s.size - 1
        self.offset: float | None = None
        if p.payload is not None:
            rows.append(self.tip)
            h = p.payload
            diag.append((h.inertia_x, h.inertia_x, h.inertia_z))
            m[self.tip] = h.mass
            self.offset = h.com_offset
        self.m = m
        self.rows = np.asarray(rows, dtype=np.intp)
        self.fb = self.f[self.rows]
        self.diag = np.asarray(diag, dtype=float).reshape(-1, 3)
        n = max(len(fn.coeffs) for fn in _FUNCS)
        coef = np.zeros((n, len(_FUNCS)))
        for col, fn in enumerate(_FUNCS):
            c = np.zeros(n)
            c[: len(fn.coeffs)] = fn.coeffs
            if col in _OVER_X:  # f'(x) / x = sum_k 2 (k + 1) c_(k+1) x^(2k)
                c = np.append(2.0 * np.arange(1, n) * c[1:], 0.0)
            coef[:, col] = c
        self.coef = coef

    def functions(self, th: FloatArray) -> FloatArray:
        """cosc, sinc, cosc'/x, sinc'/x and e1 at ``th`` (k,): shape (k, 5), the series below
        SERIES_SWITCH and the closed forms above (the functions' own branch rule)."""
        out = np.vander(th * th, self.coef.shape[0], increasing=True) @ self.coef
        big = th >= SERIES_SWITCH
        if big.any():
            xb = th[big]
            out[big] = np.column_stack(
                [
                    COSC.closed(xb),
                    SINC.closed(xb),
                    COSC.closed_derivative(xb) / xb,
                    SINC.closed_derivative(xb) / xb,
                    E1.closed(xb),
                ]
            )
        return out


_FUNCS = (COSC, SINC, COSC, SINC, E1)
_OVER_X = (2, 3)


@lru_cache(maxsize=16)
def _layout(p: WristParams) -> _Layout:
    return _Layout(p)


class _Evaluated:
    """Everything the forces need at one bending u: the mass points and the bodies."""

    def __init__(self, p: WristParams, u: FloatArray) -> None:
        lay = _layout(p)
        ux, uy = float(u[0]), float(u[1])
        a = math.hypot(ux, uy)
        th = lay.f * a
        fn = lay.functions(th)
        cc, sc, dcc, dsc = fn[:, 0], fn[:, 1], fn[:, 2], fn[:, 3]
        v = lay.f[:, None] * u[None, :]
        r = np.empty((th.size, 3))
        r[:, :2] = (lay.s * cc)[:, None] * v
        r[:, 2] = lay.s * sc
        jac = np.empty((th.size, 3, 2))
        jac[:, :2, :] = dcc[:, None, None] * (v[:, :, None] * v[:, None, :])
        jac[:, 0, 0] += cc
        jac[:, 1, 1] += cc
        jac[:, 2, :] = dsc[:, None] * v
        jac *= lay.fs[:, None, None]
        if lay.offset is not None:  # the tip row becomes the hand's centre of mass
            t, d = lay.tip, lay.offset
            st, dst = float(sc[t]), float(dsc[t])
            r[t] += d * np.array([st * ux, st * uy, math.cos(a)])
            jac[t] += d * np.array(
                [[st + dst * ux * ux, dst * ux * uy], [dst * ux * uy, st + dst * uy * uy],
                 [-st * ux, -st * uy]]
            )  # fmt: skip
        self.points = MassPoints(lay.m, r, jac)
        fb, rows = lay.fb, lay.rows
        # phi = fb (-uy, ux, 0): K = [phi]x, K^2 = phi phi^T - |phi|^2 I
        px, py = -fb * uy, fb * ux
        nb = fb.size
        k = np.zeros((nb, 3, 3))
        k[:, 0, 2], k[:, 2, 0] = py, -py
        k[:, 1, 2], k[:, 2, 1] = -px, px
        phi = np.column_stack([px, py, np.zeros(nb)])
        k2 = phi[:, :, None] * phi[:, None, :]
        n2 = px * px + py * py
        k2[:, 0, 0] -= n2
        k2[:, 1, 1] -= n2
        k2[:, 2, 2] -= n2
        scb, ccb, e1b = sc[rows, None, None], cc[rows, None, None], fn[rows, 4, None, None]
        self.R = _EYE + scb * k + ccb * k2
        jl = _EYE + ccb * k + e1b * k2
        self.Jw = fb[:, None, None] * (jl @ _S)
        self.inertia = (self.R * lay.diag[:, None, :]) @ np.swapaxes(self.R, 1, 2)


_EYE = np.eye(3)


def mass_points(p: WristParams, u: ArrayLike) -> MassPoints:
    """The rod's quadrature masses, the discs and the hand's centre of mass at curvature ``u``
    (2,) [rad] (module docstring)."""
    return _Evaluated(p, np.asarray(u, dtype=float)).points


def body_frames(p: WristParams, u: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The rigid bodies with rotational inertia at curvature ``u`` (2,) [rad]: the discs (if
    ``disc_inertia_x`` or ``disc_inertia_z``) and the hand.

    Returns
    -------
    inertia : ndarray, shape (k, 3, 3)
        Inertia about the centre of mass in the base frame, R diag(Ix, Ix, Iz) R^T [kg m^2].
    J_w : ndarray, shape (k, 3, 2)
        Angular-velocity Jacobians [1], omega = J_w u' (module docstring).
    R : ndarray, shape (k, 3, 3)
        The bodies' frames.
    """
    e = _Evaluated(p, np.asarray(u, dtype=float))
    return e.inertia, e.Jw, e.R


def base_generalised_force(
    p: WristParams,
    u: ArrayLike,
    ud: ArrayLike,
    gravity: ArrayLike,
    w: ArrayLike,
    wd: ArrayLike,
) -> FloatArray:
    """Q [N m], shape (2,): effective gravity and the fictitious forces of a moving base
    (module docstring).

    Parameters
    ----------
    p : WristParams
        The wrist (its own ``gravity`` is not used).
    u, ud : array_like, shape (2,)
        Curvature [rad] and its rate [rad/s].
    gravity : array_like, shape (3,)
        Effective gravity R^T (g - a) in the base frame [m/s^2]
        (:meth:`~softwrist.model.forearm.BasePose.effective_gravity`).
    w, wd : array_like, shape (3,)
        The base's angular velocity [rad/s] and acceleration [rad/s^2], base frame.
    """
    uu = np.asarray(u, dtype=float)
    v = np.asarray(ud, dtype=float)
    om = np.asarray(w, dtype=float)
    al = np.asarray(wd, dtype=float)
    ev = _Evaluated(p, uu)
    mp = ev.points
    # per mass: g_e - (w' x r + w x (w x r) + 2 w x r'), row by row ([w]x r = w x r)
    big_w = _cross_matrix(om)
    acc = mp.r @ (_cross_matrix(al) + big_w @ big_w).T + 2.0 * (mp.J @ v) @ big_w.T
    force = mp.m[:, None] * (np.asarray(gravity, dtype=float) - acc)
    q = (mp.J * force[:, :, None]).sum(axis=(0, 1))
    inertia, jw = ev.inertia, ev.Jw
    if inertia.shape[0]:
        omb = jw @ v  # (nb, 3): the bodies' angular velocities relative to the base
        # I (w' + w x omb) + w x I (w + omb) - (I w) x omb, with I (nb, 3, 3)
        torque = (inertia @ (al + omb @ big_w.T)[:, :, None])[:, :, 0]
        torque += (inertia @ (om + omb)[:, :, None])[:, :, 0] @ big_w.T
        torque -= _cross_rows(inertia @ om, omb)
        q = q - (jw * torque[:, :, None]).sum(axis=(0, 1))
    return np.asarray(q, dtype=float)
