"""Condensation of the MATLAB-form linear MPC into one parametric dense QP.

Prediction model ``x+ = A x + B u``, ``y = C x`` (the plant, or the plant augmented with
output-disturbance integrators), ``n`` states, ``nu`` MVs, ``ny`` outputs, horizon ``p`` and
move blocking ``b = (b_1..b_m)`` with block starts ``s_l = b_1 + .. + b_{l-1}``. The decision is
``z = [du_0 .. du_{m-1}, eps]`` (``nz = m nu + 1``) and the parameter vector is

.. math::

    \\theta = [u_{k-1},\\ x_k,\\ r(k+1..k+p),\\ u_{target}(k..k+p-1),\\ 1]
    \\quad (n_\\theta = nu + n + p\\,ny + p\\,nu + 1).

Stacked over the horizon,

.. math::

    U = S_1 u_{k-1} + T\\,du, \\qquad X = \\Phi x_k + \\Gamma U, \\qquad Y = \\bar C X,

with ``S_1 = 1_p \\otimes I``, ``T[j, l] = I`` if ``s_l <= j`` (the MV is held after the last
move), ``Phi`` the stacked ``A^i`` (i = 1..p), ``Gamma[i, j] = A^(i-1-j) B`` and
``C_bar = I_p \\otimes C``. Writing ``Y = G_\\theta \\theta + G_{du} du``, MATLAB's cost

.. math::

    J = |W_y (R - Y)|^2 + |W_u (U - U_t)|^2 + |W_{du} du|^2 + \\rho\\,\\epsilon^2
      = \\tfrac12 z^T H z + (F \\theta)^T z + \\text{const}

has a fixed Hessian ``H`` and a linear term affine in ``theta`` (the weights are divided by the
scale factors). Every bound ``lo - eps V_lo <= g_theta theta + g_z z <= hi + eps V_hi``
(outputs at ``y(k+1..k+p)``, MVs at the ``m`` block values, soft MV rates) becomes a row of
the fixed constraint matrix with bounds ``K_up theta`` / ``K_lo theta``; hard MV-rate bounds and
``eps >= 0`` are simple bounds on ``z``. Stacking

.. math::

    v = K \\theta = [f;\\ b_{upper};\\ b_{lower}], \\qquad
    K = [F;\\ K_{ub};\\ K_{up};\\ K_{lb};\\ K_{lo}],

gives the vectors of the DAQP QP ``min 0.5 z'Hz + f'z``, ``b_lower <= [z; A z] <= b_upper`` in
one matrix-vector product, and ``pred = P [theta; z]`` gives all the predictions in another
(:func:`prediction_map` for its row layout).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from softwrist.control.estimator import AugmentedModel
from softwrist.control.mpc_settings import MPCSettings, ResolvedSettings
from softwrist.control.qp import DAQP_INF
from softwrist.model.table import frozen_array

__all__ = [
    "Bounds",
    "CondensedMPC",
    "Layout",
    "block_starts",
    "bound_rows",
    "condense",
    "condensed_constraints",
    "condensed_cost",
    "prediction_map",
    "prediction_matrices",
    "tiled",
]

FloatArray = NDArray[np.float64]

Bounds = tuple[FloatArray, FloatArray, FloatArray, FloatArray]
"""Per-row ``(lo, hi, v_lo, v_hi)``: bounds and slack coefficients ``ECR * scale``."""
_Row = tuple[FloatArray, FloatArray, FloatArray]


class Layout:
    """Index layout of ``theta = [u_prev (nu), x (n), R (p ny), Ut (p nu), 1]`` and of ``z``.

    Parameters
    ----------
    n, nu, ny : int
        Numbers of (prediction-model) states, MVs and outputs.
    p, m : int
        Prediction horizon and number of free moves.

    Attributes
    ----------
    up, x, r, ut : slice
        Positions of ``u_prev``, ``x``, the stacked reference and the stacked MV target.
    one : int
        Position of the constant 1.
    n_theta, nz : int
        Lengths of ``theta`` and of ``z = [du; eps]``.
    """

    def __init__(self, n: int, nu: int, ny: int, p: int, m: int) -> None:
        self.n, self.nu, self.ny, self.p, self.m = n, nu, ny, p, m
        self.up = slice(0, nu)
        self.x = slice(nu, nu + n)
        self.r = slice(nu + n, nu + n + p * ny)
        self.ut = slice(self.r.stop, self.r.stop + p * nu)
        self.one = self.ut.stop
        self.n_theta = self.one + 1
        self.nz = m * nu + 1

    def select(self, part: slice | int) -> FloatArray:
        """Matrix picking ``theta[part]`` out of ``theta``, shape (len(part), n_theta)."""
        idx = np.arange(self.n_theta)[part]
        sel = np.zeros((np.size(idx), self.n_theta))
        sel[np.arange(np.size(idx)), idx] = 1.0
        return sel


def block_starts(blocks: tuple[int, ...]) -> NDArray[np.intp]:
    """Steps ``s_l`` at which the free moves act (cumulative block lengths), shape (m,)."""
    return np.cumsum((0, *blocks[:-1])).astype(np.intp)


def tiled(k: int, *values: FloatArray) -> Bounds:
    """Repeat each of the four per-channel vectors ``k`` times (one copy per horizon row)."""
    lo, hi, v_lo, v_hi = (np.tile(v, k) for v in values)
    return lo, hi, v_lo, v_hi


def prediction_matrices(
    A: FloatArray, B: FloatArray, p: int, blocks: tuple[int, ...]
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Prediction matrices of ``X = Phi x_k + Gamma U`` and the blocking map ``U = .. + T du``.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, nu)
    p : int
        Prediction horizon.
    blocks : tuple of int
        Move-blocking vector (summing to ``p``).

    Returns
    -------
    phi : ndarray, shape (p n, n)
    gamma : ndarray, shape (p n, p nu)
    T : ndarray, shape (p nu, m nu)
    """
    n, nu = B.shape
    powers = [np.eye(n)]
    for _ in range(p):
        powers.append(A @ powers[-1])
    phi = np.vstack(powers[1:])
    gamma = np.zeros((p * n, p * nu))
    for i in range(1, p + 1):
        for j in range(i):
            gamma[(i - 1) * n : i * n, j * nu : (j + 1) * nu] = powers[i - 1 - j] @ B
    starts = block_starts(blocks)
    T = np.kron((starts[None, :] <= np.arange(p)[:, None]).astype(float), np.eye(nu))
    return phi, gamma, T


def prediction_map(
    lay: Layout, model: AugmentedModel, phi: FloatArray, gamma: FloatArray, T: FloatArray
) -> FloatArray:
    """Map ``P`` (rows, n_theta + nz) with ``pred = P @ [theta; z]``.

    Rows of ``pred``, in order: the plant states ``x(k..k+p)`` ((p + 1) nx, the disturbance
    states left out), the MVs ``u(k..k+p-1)`` (p nu), the outputs ``y(k+1..k+p)`` (p ny), then
    the full prediction-model state ``x(k+1)`` (n) and ``u(k)`` (nu) again, so that the next
    estimator prior and the next ``u_prev`` are one contiguous block.
    """
    s1 = np.kron(np.ones((lay.p, 1)), np.eye(lay.nu))
    sel_x, sel_up = lay.select(lay.x), lay.select(lay.up)
    z_du = np.eye(lay.nz - 1, lay.nz)
    u_th, u_z = s1 @ sel_up, T @ z_du
    x_th = np.vstack((sel_x, phi @ sel_x + gamma @ u_th))
    x_z = np.vstack((np.zeros((lay.n, lay.nz)), gamma @ u_z))
    x_map = np.hstack((x_th, x_z))
    u_map = np.hstack((u_th, u_z))
    c_bar = np.kron(np.eye(lay.p), model.C)
    y_map = c_bar @ x_map[lay.n :]
    plant = (np.arange(lay.p + 1)[:, None] * lay.n + np.arange(model.nx)[None, :]).ravel()
    return np.vstack((x_map[plant], u_map, y_map, x_map[lay.n : 2 * lay.n], u_map[: lay.nu]))


def condensed_cost(
    lay: Layout,
    rs: ResolvedSettings,
    gy: tuple[FloatArray, FloatArray],
    T: FloatArray,
    settings: MPCSettings,
) -> tuple[FloatArray, FloatArray]:
    """Hessian and linear-term map of the condensed cost.

    ``J = |Wy (R - Y)|^2 + |Wu (U - Ut)|^2 + |Wdu du|^2 + rho eps^2 = 0.5 z'Hz + f'z + const``
    with ``Y = Gy_th theta + Gy_du du`` (``gy = (Gy_th, Gy_du)``) and ``U = S1 u_prev + T du``.

    Returns
    -------
    H : ndarray, shape (nz, nz)
        Symmetric Hessian.
    F : ndarray, shape (nz, n_theta)
        Linear-term map, ``f = F theta``.
    """
    gy_th, gy_du = gy
    qy = (rs.weight_y / rs.scale_y).ravel() ** 2
    qu = (rs.weight_u / rs.scale_u).ravel() ** 2
    qdu = (rs.weight_du[block_starts(settings.blocks)] / rs.scale_u).ravel() ** 2
    h_du = 2.0 * (gy_du.T @ (qy[:, None] * gy_du) + T.T @ (qu[:, None] * T) + np.diag(qdu))
    s1 = np.kron(np.ones((lay.p, 1)), np.eye(lay.nu))
    e_y = gy_th - lay.select(lay.r)
    e_u = s1 @ lay.select(lay.up) - lay.select(lay.ut)
    f_du = 2.0 * (gy_du.T @ (qy[:, None] * e_y) + T.T @ (qu[:, None] * e_u))
    H = np.zeros((lay.nz, lay.nz))
    H[:-1, :-1] = 0.5 * (h_du + h_du.T)
    H[-1, -1] = 2.0 * settings.rho_eps
    return H, np.vstack((f_du, np.zeros((1, lay.n_theta))))


def bound_rows(lay: Layout, g_th: FloatArray, g_z: FloatArray, bounds: Bounds) -> list[_Row]:
    """General rows for ``lo - eps v_lo <= g_th theta + g_z z <= hi + eps v_hi``.

    Parameters
    ----------
    lay : Layout
    g_th : ndarray, shape (k, n_theta)
    g_z : ndarray, shape (k, nz)
    bounds : Bounds
        ``(lo, hi, v_lo, v_hi)``, each shape (k,); infinite bounds mean "no bound".

    Returns
    -------
    list of (a, k_up, k_lo)
        ``a`` (nz,) is the constraint row and ``k_up``/``k_lo`` (n_theta,) give its bounds
        ``upper = k_up @ theta``, ``lower = k_lo @ theta``. A hard bound is one two-sided row; a
        soft bound needs one row per side (the slack enters each side with its own sign). A
        one-sided row is always an upper bound (a lower one is negated), so that with no
        two-sided row every lower bound is the constant -inf and only the upper bounds change
        from step to step.
    """
    lo, hi, v_lo, v_hi = bounds
    rows = []
    inf = np.zeros(lay.n_theta)
    inf[lay.one] = DAQP_INF
    for i in range(g_th.shape[0]):
        k_hi, k_lo = -g_th[i], -g_th[i].copy()
        k_hi[lay.one] += hi[i] if np.isfinite(hi[i]) else 0.0
        k_lo[lay.one] += lo[i] if np.isfinite(lo[i]) else 0.0
        fin_lo, fin_hi = bool(np.isfinite(lo[i])), bool(np.isfinite(hi[i]))
        if v_lo[i] == 0.0 and v_hi[i] == 0.0 and fin_lo and fin_hi:
            rows.append((g_z[i], k_hi, k_lo))
            continue
        if v_lo[i] == 0.0 and v_hi[i] == 0.0 and (fin_lo or fin_hi):
            rows.append((g_z[i], k_hi, -inf) if fin_hi else (-g_z[i], -k_lo, -inf))
            continue
        for fin, coef, sign, k in ((fin_hi, -v_hi[i], 1.0, k_hi), (fin_lo, v_lo[i], -1.0, k_lo)):
            if fin:  # sign a z <= sign k theta: the upper side, or the negated lower side
                a = g_z[i].copy()
                a[-1] = coef
                rows.append((sign * a, sign * k, -inf))
    return rows


def condensed_constraints(
    lay: Layout, rs: ResolvedSettings, gy: tuple[FloatArray, FloatArray]
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Constraints of the condensed QP.

    Output bounds at ``y(k+1..k+p)``, MV bounds at the ``m`` block values
    ``u_l = u_prev + sum_{q<=l} du_q`` (the MV is constant in a block) and soft MV-rate bounds
    as general rows; hard MV-rate bounds and ``eps >= 0`` as simple bounds on ``z``.

    Returns
    -------
    a : ndarray, shape (mc, nz)
        General constraint matrix.
    k_up, k_lo : ndarray, shape (mc, n_theta)
        Bound maps, ``upper = k_up @ theta``, ``lower = k_lo @ theta``.
    lb, ub : ndarray, shape (nz,)
        Simple bounds on ``z`` (infinite where unbounded).
    """
    p, m, nu = lay.p, lay.m, lay.nu
    su, sy = rs.scale_u, rs.scale_y
    zero_col = np.zeros((p * lay.ny, 1))
    rows = bound_rows(
        lay,
        gy[0],
        np.hstack((gy[1], zero_col)),
        tiled(p, rs.y_min, rs.y_max, rs.ecr_y_min * sy, rs.ecr_y_max * sy),
    )
    u_th = np.kron(np.ones((m, 1)), np.eye(nu)) @ lay.select(lay.up)
    u_z = np.hstack((np.kron(np.tril(np.ones((m, m))), np.eye(nu)), np.zeros((m * nu, 1))))
    rows += bound_rows(
        lay, u_th, u_z, tiled(m, rs.u_min, rs.u_max, rs.ecr_u_min * su, rs.ecr_u_max * su)
    )
    soft = np.tile((rs.ecr_du_min > 0) | (rs.ecr_du_max > 0), m)
    du_lo, du_hi, v_lo, v_hi = tiled(
        m, rs.du_min, rs.du_max, rs.ecr_du_min * su, rs.ecr_du_max * su
    )
    sel = np.eye(m * nu, lay.nz)[soft]
    rows += bound_rows(
        lay,
        np.zeros((sel.shape[0], lay.n_theta)),
        sel,
        (du_lo[soft], du_hi[soft], v_lo[soft], v_hi[soft]),
    )
    lb = np.append(np.where(soft, -np.inf, du_lo), 0.0)
    ub = np.append(np.where(soft, np.inf, du_hi), np.inf)
    if not rows:
        return np.zeros((0, lay.nz)), *(np.zeros((0, lay.n_theta)),) * 2, lb, ub
    a, k_up, k_lo = (np.array(c) for c in zip(*rows, strict=True))
    return a, k_up, k_lo, lb, ub


@dataclass(frozen=True, eq=False)
class CondensedMPC:
    """The condensed MPC QP (see the module docstring); ``LinearMPC.table``, the numbers the
    MPC step computes with (frozen, the arrays read-only).

    Attributes
    ----------
    layout : Layout
        Layout of ``theta`` and ``z``.
    H : ndarray, shape (nz, nz)
        Hessian (cost weight units: 1 / scale^2 of the decision variables).
    A : ndarray, shape (mc, nz)
        General constraint matrix.
    K : ndarray, shape (nz + 2 (nz + mc), n_theta)
        C-contiguous ``[F; K_ub; K_up; K_lb; K_lo]``: ``K @ theta = [f; b_upper; b_lower]``
        with DAQP's stacking (simple bounds first, clipped to ``±DAQP_INF``).
    P : ndarray, shape (rows, n_theta + nz)
        C-contiguous prediction map of :func:`prediction_map`.
    """

    layout: Layout
    H: FloatArray
    A: FloatArray
    K: FloatArray
    P: FloatArray

    @property
    def n_bounds(self) -> int:
        """Length ``nz + mc`` of each DAQP-stacked bound vector."""
        return self.layout.nz + int(self.A.shape[0])

    @cached_property
    def lower_const(self) -> bool:
        """True when ``b_lower`` does not depend on ``theta`` (no two-sided general row, see
        :func:`bound_rows`): it is then written once and only ``[f; b_upper]`` per step."""
        lower = self.K[self.layout.nz + self.n_bounds :]
        return not np.any(np.delete(lower, self.layout.one, axis=1))

    @cached_property
    def K_hot(self) -> FloatArray:
        """The rows of ``K`` a step recomputes, read-only: ``[F; K_ub; K_up]``
        (nz + n_bounds, n_theta) when :attr:`lower_const`, else all of ``K``."""
        return self.K[: self.layout.nz + self.n_bounds] if self.lower_const else self.K


def condense(model: AugmentedModel, rs: ResolvedSettings, settings: MPCSettings) -> CondensedMPC:
    """Condense the MPC problem of ``model`` and ``settings`` into one parametric QP.

    Parameters
    ----------
    model : AugmentedModel
        Prediction model (``nx`` plant states plus the disturbance states).
    rs : ResolvedSettings
        ``settings`` resolved for the model's ``ny`` outputs and ``nu`` MVs.
    settings : MPCSettings
        Horizons, blocking, slack weight.

    Returns
    -------
    CondensedMPC
    """
    nu, ny = model.B.shape[1], model.C.shape[0]
    lay = Layout(model.n, nu, ny, settings.p, settings.n_moves)
    phi, gamma, T = prediction_matrices(model.A, model.B, lay.p, settings.blocks)
    P = prediction_map(lay, model, phi, gamma, T)
    y_start = (lay.p + 1) * model.nx + lay.p * nu
    y_rows = P[y_start : y_start + lay.p * ny]
    gy = (y_rows[:, : lay.n_theta], y_rows[:, lay.n_theta : -1])
    H, F = condensed_cost(lay, rs, gy, T, settings)
    a_con, k_up, k_lo, lb, ub = condensed_constraints(lay, rs, gy)
    k_ub, k_lb = np.zeros((lay.nz, lay.n_theta)), np.zeros((lay.nz, lay.n_theta))
    k_ub[:, lay.one] = np.clip(ub, -DAQP_INF, DAQP_INF)
    k_lb[:, lay.one] = np.clip(lb, -DAQP_INF, DAQP_INF)
    K = np.ascontiguousarray(np.vstack((F, k_ub, k_up, k_lb, k_lo)))
    return CondensedMPC(lay, frozen_array(H), frozen_array(a_con), frozen_array(K), frozen_array(P))
