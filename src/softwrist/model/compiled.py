"""The model compiled for the simulator's and controller's inner loops.

The inertia functions of :mod:`softwrist.model.inertia` are sums and products of even
functions of the bending angle. This module folds all of them, for one set of parameters, into
two power series in a^2, once:

    m(a) = sum_k cm_k a^(2k),    w(a) = sum_k cw_k a^(2k),

(with the hand's terms obtained by multiplying series), so that the hot path evaluates two
Horner polynomials in plain Python floats instead of dozens of small numpy calls. The folded
series are exact to rounding for |a| < ``COMPILED_RANGE`` = 2 rad (beyond the workspace
|a| <= pi/2; tests check them against the closed-form path of
:func:`~softwrist.model.inertia.inertia_profile`, which is used above that); up to
``NEAR_RANGE`` = 1 rad the terms that cannot change a double there are dropped (9 of 14 kept).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from softwrist.model.dynamics import (
    actuation_matrix,
    damping_coefficient,
    gravity_gradient,
    sliding_inertia,
    tip_jacobian,
)
from softwrist.model.functions import COSC, K1, K2_OVER_X2, N_TERMS, PA2, PG2, SINC
from softwrist.model.inertia import inertia_profile
from softwrist.model.params import WristParams
from softwrist.model.table import frozen_array

__all__ = ["COMPILED_RANGE", "CompiledTable", "CompiledWrist", "HornerSeries"]

#: |a| below which the folded series are used [rad].
COMPILED_RANGE = 2.0
#: |a| up to which the folded series are cut to the terms that matter there [rad].
NEAR_RANGE = 1.0

FloatArray = NDArray[np.float64]


def _mul(a: FloatArray, b: FloatArray) -> FloatArray:
    """Product of two series in a^2, truncated to N_TERMS coefficients."""
    return np.convolve(a, b)[:N_TERMS]


def _scaled(coeffs: tuple[float, ...], u: float) -> FloatArray:
    """Coefficients of f(u a) from those of f(a)."""
    return np.asarray(coeffs) * u ** (2 * np.arange(N_TERMS))


def _series(p: WristParams) -> tuple[FloatArray, FloatArray]:
    rod = p.rod_mass * p.length**2
    cm = rod / 3 * np.asarray(K1.coeffs)
    cw = rod / 4 * np.asarray(K2_OVER_X2.coeffs)
    for s in p.disc_positions:
        u = s / p.length
        c4 = p.disc_mass * s**4 / p.length**2
        cm = cm + c4 * _scaled(PA2.coeffs, u)
        cw = cw + c4 * _scaled(PG2.coeffs, u)
        sinc_u = _scaled(SINC.coeffs, u)
        ix, iz = p.disc_inertia_x, p.disc_inertia_z
        cm[0] += ix * u**2
        cw = cw + u**2 * ((ix - iz) * _mul(sinc_u, sinc_u) + 2 * iz * _scaled(COSC.coeffs, u))
    h = p.payload
    if h is not None:
        k = np.arange(N_TERMS)
        b = p.length * np.asarray(COSC.coeffs) + h.com_offset * np.asarray(SINC.coeffs)
        drho = (2 * k + 1) * b  # d(a b)/da, even
        cos_c = np.array([(-1) ** j / math.factorial(2 * j) for j in range(N_TERMS)])
        z = p.length * np.asarray(SINC.coeffs) + h.com_offset * cos_c
        dz_over_a = np.append(2 * k[1:] * z[1:], 0.0)  # z'(a) / a
        dz2 = np.concatenate([[0.0], _mul(dz_over_a, dz_over_a)[:-1]])  # z'^2 = a^2 (z'/a)^2
        sc = np.asarray(SINC.coeffs)
        cm = cm + h.mass * (_mul(drho, drho) + dz2)
        cm[0] += h.inertia_x
        cw = cw + h.mass * _mul(b, b) + (h.inertia_x - h.inertia_z) * _mul(sc, sc)
        cw = cw + 2 * h.inertia_z * np.asarray(COSC.coeffs)
    return cm, cw


def _trim(cm: FloatArray, cw: FloatArray, a_max: float) -> tuple[FloatArray, FloatArray]:
    """Drop trailing terms that cannot change a double at |a| < ``a_max`` [rad]."""
    scale = a_max ** (2 * np.arange(len(cm)))
    keep = max(
        int(np.max(np.flatnonzero(np.abs(c) * scale > 1e-18 * abs(c[0])), initial=0)) + 1
        for c in (cm, cw)
    )
    return cm[:keep], cw[:keep]


@dataclass(frozen=True, eq=False)
class HornerSeries:
    """The series of m, w and of m'/a, w'/a for one range of |a|, as the step folds them.

    Attributes
    ----------
    rows : ndarray, shape (k, 4), read-only
        ``(c_m, c_w, c_m', c_w')`` per power of a^2, highest first, without the constants:
        m = sum c_m a^(2j) [kg m^2], and the series of m'/a, w'/a [kg m^2 / rad^2].
    m0, w0 : float
        The constant terms of m and w [kg m^2].
    """

    rows: FloatArray
    m0: float
    w0: float

    @classmethod
    def of(cls, cm: FloatArray, cw: FloatArray) -> HornerSeries:
        """The series of coefficients ``cm``, ``cw`` (shape (N,), lowest power first)."""
        dcm = [2 * k * c for k, c in enumerate(cm)]
        dcw = [2 * k * c for k, c in enumerate(cw)]
        rows = np.column_stack([cm[1:], cw[1:], dcm[1:], dcw[1:]])[::-1]
        return cls(frozen_array(rows.reshape(-1, 4)), float(cm[0]), float(cw[0]))

    @cached_property
    def all(self) -> tuple[tuple[float, float, float, float], ...]:
        """:attr:`rows` as tuples of floats (the scalar hot path iterates these)."""
        return tuple((float(a), float(b), float(c), float(d)) for a, b, c, d in self.rows)

    @cached_property
    def radial(self) -> tuple[tuple[float, float], ...]:
        """The ``(c_m, c_m')`` columns of :attr:`rows` as tuples of floats."""
        return tuple((float(a), float(c)) for a, _, c, _ in self.rows)


@dataclass(frozen=True, eq=False)
class CompiledTable:
    """The numbers :class:`CompiledWrist` computes with (its ``table``).

    Attributes
    ----------
    near, far : HornerSeries
        The folded series for |a| <= ``NEAR_RANGE`` and for ``NEAR_RANGE`` < |a| <
        ``COMPILED_RANGE`` [rad].
    sliding : tuple of float
        The tendons' sliding inertia (s11, s12, s22) [kg m^2] added to M(u).
    kb : float
        Bending stiffness [N m / rad].
    beta : float
        Viscous damping [N m s / rad].
    B : ndarray, shape (2, N_t), read-only
        Actuation map [m], Q = B F.
    """

    near: HornerSeries
    far: HornerSeries
    sliding: tuple[float, float, float]
    kb: float
    beta: float
    B: FloatArray

    @cached_property
    def columns(self) -> tuple[tuple[float, float], ...]:
        """The columns ``(b_x, b_y)`` of :attr:`B`, one per tendon, as floats [m]."""
        return tuple((float(bx), float(by)) for bx, by in self.B.T)


class CompiledWrist:
    """Fast scalar evaluation of the consistent model for one parameter set.

    Parameters
    ----------
    p : WristParams
        The wrist (consistent variant; gravity is not compiled, see ``gravity_on``).

    Attributes
    ----------
    params : WristParams
        The parameters it was compiled from.
    table : CompiledTable
        The folded series, sliding inertia, stiffness, damping and actuation map every method
        computes with (frozen).
    """

    def __init__(self, p: WristParams) -> None:
        self.params = p
        cm, cw = _trim(*_series(p), COMPILED_RANGE)
        s = sliding_inertia(p)
        self.table = CompiledTable(
            near=HornerSeries.of(*_trim(cm, cw, NEAR_RANGE)),  # 9 terms instead of 14 here
            far=HornerSeries.of(cm, cw),
            sliding=(float(s[0, 0]), float(s[0, 1]), float(s[1, 1])),
            kb=float(p.stiffness),
            beta=float(damping_coefficient(p)),
            B=frozen_array(actuation_matrix(p)),
        )

    @property
    def kb(self) -> float:
        """Bending stiffness [N m / rad] (``table.kb``)."""
        return self.table.kb

    @property
    def beta(self) -> float:
        """Viscous damping [N m s / rad] (``table.beta``)."""
        return self.table.beta

    @property
    def B(self) -> FloatArray:
        """Actuation map (2, N_t) [m] (``table.B``, read-only)."""
        return self.table.B

    def horner_table(self, near: bool) -> tuple[FloatArray, float, float]:
        """The Horner rows of :meth:`profile` for |a| <= ``NEAR_RANGE`` (``near``) or above.

        Returns
        -------
        rows : ndarray, shape (k, 4)
            ``(c_m, c_w, c_m', c_w')`` per power, highest first, without the constants, as
            :meth:`profile` folds them (m'/a and w'/a series).
        m0, w0 : float
            The constant terms of m and w [kg m^2].
        """
        h = self.table.near if near else self.table.far
        return np.array(h.rows), h.m0, h.w0

    @property
    def sliding(self) -> tuple[float, float, float]:
        """The tendons' sliding inertia (s11, s12, s22) [kg m^2] added to M(u)."""
        return self.table.sliding

    @property
    def coefficients(self) -> tuple[FloatArray, FloatArray]:
        """Series coefficients (cm, cw) of m(a) and w(a), lowest power first, shape (N,)."""
        far = self.table.far
        return np.append(far.m0, far.rows[::-1, 0]), np.append(far.w0, far.rows[::-1, 1])

    def profile(self, a: float) -> tuple[float, float, float, float]:
        """m(a), m'(a), w(a), w'(a) [kg m^2, kg m^2 / rad]."""
        x2 = a * a
        tab = self.table
        h = tab.near if x2 <= NEAR_RANGE * NEAR_RANGE else tab.far
        if h is tab.far and abs(a) >= COMPILED_RANGE:
            ip = inertia_profile(self.params, a)
            return ip.m, ip.dm, ip.w, ip.dw
        m = w = dm = dw = 0.0
        for c, cw, dc, dcw in h.all:
            m = m * x2 + c
            w = w * x2 + cw
            dm = dm * x2 + dc
            dw = dw * x2 + dcw
        return m * x2 + h.m0, dm * a, w * x2 + h.w0, dw * a

    def radial(self, a: float) -> tuple[float, float]:
        """m(a) and m'(a) only [kg m^2, kg m^2 / rad] (the planar inner loop needs no more)."""
        x2 = a * a
        tab = self.table
        h = tab.near if x2 <= NEAR_RANGE * NEAR_RANGE else tab.far
        if h is tab.far and abs(a) >= COMPILED_RANGE:
            ip = inertia_profile(self.params, a)
            return ip.m, ip.dm
        m = dm = 0.0
        for c, dc in h.radial:
            m = m * x2 + c
            dm = dm * x2 + dc
        return m * x2 + h.m0, dm * a

    def planar(self, a: float, cos2_sum: float) -> tuple[float, float]:
        """Planar M(a) and C(a) = M'(a) / 2 for tendons with sum cos^2(gamma - phi_i) given."""
        m, dm = self.radial(a)
        t = self.params.tendons
        return m + t.mass * t.radius**2 * cos2_sum, 0.5 * dm

    def generalised_force(
        self,
        ux: float,
        uy: float,
        tensions: Sequence[float],
        tip_force: ArrayLike | None = None,
    ) -> tuple[float, float]:
        """Q = B F + J(u)^T f - grad V(u) [N m]: everything that drives the wrist but its own
        inertia, elasticity and damping, the ``q`` of :meth:`acceleration`.

        Parameters
        ----------
        ux, uy : float
            Curvature [rad].
        tensions : sequence of float, length N_t
            Tendon tensions F [N] in the order of ``params.tendons.angles``.
        tip_force : array_like, shape (3,), optional
            External force f at the tip in the base frame [N]
            (:func:`~softwrist.model.dynamics.tip_jacobian`).
        """
        qx = qy = 0.0
        for (bx, by), f in zip(self.table.columns, tensions, strict=True):
            qx += bx * f
            qy += by * f
        if tip_force is not None:
            q = tip_jacobian((ux, uy), self.params).T @ np.asarray(tip_force, dtype=float)
            qx, qy = qx + float(q[0]), qy + float(q[1])
        if self.params.gravity_on:
            g = gravity_gradient(self.params, (ux, uy))
            qx, qy = qx - float(g[0]), qy - float(g[1])
        return qx, qy

    def _terms(
        self, ux: float, uy: float, vx: float, vy: float
    ) -> tuple[float, float, float, float, float]:
        """Mass matrix (m11, m12, m22) [kg m^2] and the model's own forces
        c + kb u + beta u' (bx, by) [N m] at (u, u')."""
        a = math.hypot(ux, uy)
        if a > 0.0:
            ex, ey = ux / a, uy / a
        else:
            ex, ey = 1.0, 0.0
        m, dm, w, dw = self.profile(a)
        pr = ex * vx + ey * vy
        tr = -ey * vx + ex * vy
        mw_a = (m - w) / a if a > 0.0 else 0.0
        radial = 0.5 * dm * pr * pr + (mw_a - 0.5 * dw) * tr * tr
        tang = dw * pr * tr
        tab = self.table
        kb, beta = tab.kb, tab.beta
        bx = (radial * ex - tang * ey) + kb * ux + beta * vx
        by = (radial * ey + tang * ex) + kb * uy + beta * vy
        d = m - w
        s11, s12, s22 = tab.sliding
        return w + d * ex * ex + s11, d * ex * ey + s12, w + d * ey * ey + s22, bx, by

    def acceleration(
        self, ux: float, uy: float, vx: float, vy: float, qx: float, qy: float
    ) -> tuple[float, float]:
        """u'' [rad / s^2] for state (u, u') and an applied generalised force Q [N m].

        Q is everything but the model's own forces: tendons and external loads (gravity is
        not included here). Same equations as :func:`~softwrist.model.dynamics.dynamics_terms`.
        """
        m11, m12, m22, bx, by = self._terms(ux, uy, vx, vy)
        fx, fy = qx - bx, qy - by
        det = m11 * m22 - m12 * m12
        return (m22 * fx - m12 * fy) / det, (m11 * fy - m12 * fx) / det

    def inverse_dynamics(
        self, ux: float, uy: float, vx: float, vy: float, ax: float, ay: float
    ) -> tuple[float, float]:
        """Q = M(u) u'' + c(u, u') + kb u + beta u' [N m] (no gravity): the generalised force
        that gives the acceleration u'' = (ax, ay) [rad / s^2] at state (u, u'); the inverse
        of :meth:`acceleration`."""
        m11, m12, m22, bx, by = self._terms(ux, uy, vx, vy)
        return m11 * ax + m12 * ay + bx, m12 * ax + m22 * ay + by
