"""Lagrangian dynamics of the wrist in Cartesian curvature coordinates u = (ux, uy).

Equation of motion (docs/model.md Section 5, written in u so that the straight pose is regular):

    M(u) u'' + c(u, u') + kb u + beta u' + grad V(u) = B F + J_tip^T f_tip

with (see :mod:`softwrist.model.inertia` for m, w):

* ``M = w I + (m - w) e e^T + m2 r^2 sum_i n_i n_i^T``, e = u / a, n_i = (cos phi_i, sin phi_i);
* ``c = e [m'/2 p^2 + ((m - w)/a - w'/2) t^2] + t_hat w' p t`` with p = e.u' (= a'),
  t = t_hat.u' (= a g'), t_hat = (-e_y, e_x): the polar Lagrange equations rewritten in u;
* ``B = r [n_1 .. n_N]`` (2, N): virtual work of tendon i shortening by q_i = r n_i.u;
* ``beta = 2 zeta sqrt(kb M(0))`` (Rayleigh dissipation beta |u'|^2 / 2);
* ``V = -(H(a) g_xy.u + Z(a) g_z)`` (zero unless ``gravity_on``).

Every term tends to a finite limit at a = 0; where e is undefined its coefficient vanishes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from softwrist.model.functions import COSC, SINC
from softwrist.model.inertia import gravity_profile, inertia_profile
from softwrist.model.params import WristParams

__all__ = [
    "DynamicsTerms",
    "actuation_matrix",
    "damping_coefficient",
    "dynamics_terms",
    "energies",
    "forward_dynamics",
    "gravity_gradient",
    "gravity_matrix",
    "sliding_inertia",
    "tip_jacobian",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class DynamicsTerms:
    """The named terms of the equation of motion at one state, in u = (ux, uy).

    Attributes
    ----------
    M : ndarray, shape (2, 2)
        Mass matrix [kg m^2].
    coriolis : ndarray, shape (2,)
        Coriolis and centrifugal generalised force c(u, u') [N m].
    stiffness : ndarray, shape (2,)
        Elastic force kb u [N m].
    damping : ndarray, shape (2,)
        Viscous force beta u' [N m].
    gravity : ndarray, shape (2,)
        grad V [N m] (zeros when gravity is off).
    B : ndarray, shape (2, N_t)
        Actuation map: generalised force per tendon tension [m].
    """

    M: FloatArray
    coriolis: FloatArray
    stiffness: FloatArray
    damping: FloatArray
    gravity: FloatArray
    B: FloatArray

    @property
    def bias(self) -> FloatArray:
        """Everything but inertia and inputs: c + kb u + beta u' + grad V [N m], shape (2,)."""
        return self.coriolis + self.stiffness + self.damping + self.gravity


def _frame(u: FloatArray) -> tuple[float, FloatArray, FloatArray]:
    """Bending angle a and unit vectors e (radial) and t_hat (tangential); e = x at a = 0."""
    a = math.hypot(u[0], u[1])
    e = u / a if a > 0.0 else np.array([1.0, 0.0])
    return a, e, np.array([-e[1], e[0]])


def sliding_inertia(p: WristParams) -> FloatArray:
    """Tendon sliding inertia m2 r^2 sum_i n_i n_i^T [kg m^2], shape (2, 2)."""
    n = actuation_matrix(p) / p.tendons.radius
    return p.tendons.mass * p.tendons.radius**2 * (n @ n.T)


def actuation_matrix(p: WristParams) -> FloatArray:
    """B = r [cos phi_i; sin phi_i] [m], shape (2, N_t): Q_u = B F for tensions F [N]."""
    phi = np.asarray(p.tendons.angles)
    return p.tendons.radius * np.vstack([np.cos(phi), np.sin(phi)])


def damping_coefficient(p: WristParams) -> float:
    """Viscous coefficient beta = 2 zeta sqrt(kb M(0)) [N m s / rad]."""
    m0 = inertia_profile(p, 0.0).m + float(sliding_inertia(p)[0, 0])
    return 2.0 * p.damping_ratio * math.sqrt(p.stiffness * m0)


def gravity_gradient(p: WristParams, u: ArrayLike) -> FloatArray:
    """grad V(u) [N m], shape (2,): the gradient of the gravitational potential of the discs,
    backbone, tendons and hand at curvature ``u`` = (ux, uy) [rad], so gravity's generalised
    force is -grad V (zeros when ``p.gravity_on`` is off)."""
    if not p.gravity_on:
        return np.zeros(2)
    return np.asarray(gravity_matrix(p, u) @ np.asarray(p.gravity, dtype=float), dtype=float)


def gravity_matrix(p: WristParams, u: ArrayLike) -> FloatArray:
    """grad V(u) per unit of each gravity component, shape (2, 3) [N m / (m/s^2)]: grad V is
    linear in the gravity vector g (3,) [m/s^2] of the base frame, ``grad V = G(u) g``
    (:func:`gravity_gradient` is ``G(u) p.gravity``; ``p.gravity`` and ``p.gravity_on`` are
    not read here)."""
    uu = np.asarray(u, dtype=float)
    gp = gravity_profile(p, math.hypot(float(uu[0]), float(uu[1])))
    plane = np.array([[gp.h, 0.0, 0.0], [0.0, gp.h, 0.0]])
    row = np.array([gp.dh_over_a * uu[0], gp.dh_over_a * uu[1], gp.dz_over_a])
    return np.asarray(-(plane + np.outer(uu, row)), dtype=float)


def dynamics_terms(q: ArrayLike, qd: ArrayLike, p: WristParams) -> DynamicsTerms:
    """All terms of the equation of motion at u = q, u' = qd (module docstring).

    Parameters
    ----------
    q : array_like, shape (2,)
        Curvature coordinates (ux, uy) [rad].
    qd : array_like, shape (2,)
        Their rates [rad / s].
    p : WristParams
        The wrist (consistent variant; the paper-printed terms are planar only, see
        :mod:`softwrist.model.planar`).

    Returns
    -------
    DynamicsTerms
    """
    u = np.asarray(q, dtype=float)
    ud = np.asarray(qd, dtype=float)
    a, e, t_hat = _frame(u)
    ip = inertia_profile(p, a)
    mass = ip.w * np.eye(2) + (ip.m - ip.w) * np.outer(e, e) + sliding_inertia(p)
    pr, tr = float(e @ ud), float(t_hat @ ud)
    m_minus_w_over_a = (ip.m - ip.w) / a if a > 0.0 else 0.0
    radial = 0.5 * ip.dm * pr**2 + (m_minus_w_over_a - 0.5 * ip.dw) * tr**2
    cor = radial * e + ip.dw * pr * tr * t_hat
    return DynamicsTerms(
        M=mass,
        coriolis=cor,
        stiffness=p.stiffness * u,
        damping=damping_coefficient(p) * ud,
        gravity=gravity_gradient(p, u),
        B=actuation_matrix(p),
    )


def tip_jacobian(q: ArrayLike, p: WristParams) -> FloatArray:
    """J = dP(l)/du [m / rad], shape (3, 2), with P(l) = l (cosc(a) u, sinc(a)).

    ``J = l [[cosc I + (cosc'/a) u u^T], [(sinc'/a) u^T]]``; a tip force f [N] gives the
    generalised force J^T f [N m].
    """
    u = np.asarray(q, dtype=float)
    a = math.hypot(u[0], u[1])
    top = float(COSC(a)) * np.eye(2) + float(COSC.derivative_over_x(a)) * np.outer(u, u)
    bottom = float(SINC.derivative_over_x(a)) * u
    return p.length * np.vstack([top, bottom])


def forward_dynamics(
    q: ArrayLike,
    qd: ArrayLike,
    tensions: ArrayLike,
    p: WristParams,
    tip_force: ArrayLike | None = None,
) -> FloatArray:
    """Accelerations u'' [rad / s^2], shape (2,), from state, tendon tensions and a tip force.

    Parameters
    ----------
    q, qd : array_like, shape (2,)
        (ux, uy) [rad] and rates [rad / s].
    tensions : array_like, shape (N_t,)
        Tendon tensions F [N] in the order of ``p.tendons.angles``.
    p : WristParams
        The wrist.
    tip_force : array_like, shape (3,), optional
        External force at the tip in the base frame [N].
    """
    terms = dynamics_terms(q, qd, p)
    rhs = terms.B @ np.asarray(tensions, dtype=float) - terms.bias
    if tip_force is not None:
        rhs = rhs + tip_jacobian(q, p).T @ np.asarray(tip_force, dtype=float)
    return np.asarray(np.linalg.solve(terms.M, rhs), dtype=float)


def energies(q: ArrayLike, qd: ArrayLike, p: WristParams) -> tuple[float, float, float]:
    """Kinetic 1/2 u'^T M u', elastic 1/2 kb |u|^2 and gravitational V energies [J]."""
    u = np.asarray(q, dtype=float)
    ud = np.asarray(qd, dtype=float)
    terms = dynamics_terms(u, ud, p)
    kinetic = 0.5 * float(ud @ terms.M @ ud)
    elastic = 0.5 * p.stiffness * float(u @ u)
    grav = 0.0
    if p.gravity_on:
        a = math.hypot(u[0], u[1])
        gp = gravity_profile(p, a)
        grav = -(gp.h * float(np.asarray(p.gravity[:2]) @ u) + gp.z * float(p.gravity[2]))
    return kinetic, elastic, grav
