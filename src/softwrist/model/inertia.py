"""Axisymmetric inertia and gravity profiles of the wrist (docs/model.md Sections 3-4).

Everything that moves transversally (backbone, the tendons' transverse motion, discs, disc
rotation, the hand) has a kinetic energy of the form

    T = 1/2 [ m(a) a'^2 + a^2 w(a) g'^2 ] = 1/2 u'^T [ w I + (m - w) e e^T ] u',   e = u / a,

with two even functions of the bending angle a: the *radial* inertia m(a) (the paper's M11
without the tendon sliding term) and the *tangential* inertia w(a) = M22 / a^2, with
m(0) = w(0). The tendons' axial sliding adds 1/2 m2 sum_i q_i'^2, a constant matrix in (ux, uy).

Per component (u_j = s_j / l, theta_j = a u_j, m_r = m1 + N_t m2):

* backbone + tendons: m = m_r l^2 K1(a) / 3, w = m_r l^2 K2(a) / (4 a^2);
* discs as point masses: m = m3 sum (s_j^4 / l^2) pa2(theta_j),
  w = m3 sum (s_j^4 / l^2) pg2(theta_j);
* disc rotation (inertia Ix, Iz): m = Ix sum u_j^2,
  w = sum u_j^2 [(Ix - Iz) sinc^2(theta_j) + 2 Iz cosc(theta_j)];
* the hand at the tip: m = m_h (rho'^2 + z'^2) + Ixh,
  w = m_h b^2 + (Ixh - Izh) sinc^2(a) + 2 Izh cosc(a);

with the hand's centre of mass at radius rho = a b(a), b = l cosc(a) + d sinc(a), and height
z = l sinc(a) + d cos(a). The potential of gravity g is
V = -sum_k m_k [H_k(a) (g_xy . u) + Z_k(a) g_z].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from softwrist.model.functions import COSC, E1, K1, K2_OVER_X2, PA2, PG2, SINC
from softwrist.model.params import WristParams

__all__ = ["GravityProfile", "InertiaProfile", "gravity_profile", "inertia_profile"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class InertiaProfile:
    """Radial and tangential inertia at one bending angle a.

    Attributes
    ----------
    m, dm : float
        Radial inertia m(a) [kg m^2] and dm/da [kg m^2 / rad].
    w, dw : float
        Tangential inertia w(a) = M22 / a^2 [kg m^2] and dw/da.
    """

    m: float
    dm: float
    w: float
    dw: float


def _discs(p: WristParams, a: float) -> tuple[float, float, float, float]:
    u = np.asarray(p.disc_positions) / p.length
    th = a * u
    c4 = p.disc_mass * np.asarray(p.disc_positions) ** 4 / p.length**2
    m = float(np.sum(c4 * PA2(th)))
    dm = float(np.sum(c4 * u * PA2.derivative(th)))
    w = float(np.sum(c4 * PG2(th)))
    dw = float(np.sum(c4 * u * PG2.derivative(th)))
    ix, iz = p.disc_inertia_x, p.disc_inertia_z
    if ix or iz:
        sc, dsc = SINC(th), SINC.derivative(th)
        cc, dcc = COSC(th), COSC.derivative(th)
        m += ix * float(np.sum(u**2))
        w += float(np.sum(u**2 * ((ix - iz) * sc**2 + 2 * iz * cc)))
        dw += float(np.sum(u**3 * ((ix - iz) * 2 * sc * dsc + 2 * iz * dcc)))
    return m, dm, w, dw


def _payload(p: WristParams, a: float) -> tuple[float, float, float, float]:
    h = p.payload
    if h is None:
        return 0.0, 0.0, 0.0, 0.0
    el, d = p.length, h.com_offset
    sc, dsc, d2sc = float(SINC(a)), float(SINC.derivative(a)), float(SINC.second_derivative(a))
    cc, dcc, d2cc = float(COSC(a)), float(COSC.derivative(a)), float(COSC.second_derivative(a))
    b, db, d2b = el * cc + d * sc, el * dcc + d * dsc, el * d2cc + d * d2sc
    drho, d2rho = b + a * db, 2 * db + a * d2b
    dz, d2z = el * dsc - d * np.sin(a), el * d2sc - d * np.cos(a)
    m = h.mass * (drho**2 + dz**2) + h.inertia_x
    dm = 2 * h.mass * (drho * d2rho + dz * d2z)
    w = h.mass * b**2 + (h.inertia_x - h.inertia_z) * sc**2 + 2 * h.inertia_z * cc
    dw = 2 * h.mass * b * db + (h.inertia_x - h.inertia_z) * 2 * sc * dsc + 2 * h.inertia_z * dcc
    return m, dm, w, dw


def inertia_profile(p: WristParams, a: float) -> InertiaProfile:
    """Radial and tangential inertia of the consistent model at bending angle ``a`` [rad].

    Parameters
    ----------
    p : WristParams
        The wrist.
    a : float
        Bending angle alpha [rad]; the functions are even, so its sign does not matter.

    Returns
    -------
    InertiaProfile
        m, dm/da, w, dw/da (table in the module docstring).
    """
    rod = p.rod_mass * p.length**2
    m = rod * float(K1(a)) / 3
    dm = rod * float(K1.derivative(a)) / 3
    w = rod * float(K2_OVER_X2(a)) / 4
    dw = rod * float(K2_OVER_X2.derivative(a)) / 4
    parts = (_discs(p, a), _payload(p, a))
    return InertiaProfile(
        m + sum(x[0] for x in parts),
        dm + sum(x[1] for x in parts),
        w + sum(x[2] for x in parts),
        dw + sum(x[3] for x in parts),
    )


@dataclass(frozen=True)
class GravityProfile:
    """Mass-weighted height functions of the potential V = -(H (g_xy . u) + Z g_z).

    Attributes
    ----------
    h, dh_over_a : float
        sum_k m_k H_k(a) [kg m / rad] and its derivative divided by a.
    z, dz_over_a : float
        sum_k m_k Z_k(a) [kg m] and its derivative divided by a.
    """

    h: float
    dh_over_a: float
    z: float
    dz_over_a: float


def gravity_profile(p: WristParams, a: float) -> GravityProfile:
    """Mass-weighted horizontal and vertical position functions at bending angle ``a``.

    Each mass k sits at ``(H_k(a) ux, H_k(a) uy, Z_k(a))``: the rod's mean point
    ``l (e1(a) u, cosc(a))``, disc j at ``s_j (u_j cosc(theta_j) u, sinc(theta_j))`` and the
    hand's centre of mass at ``(b(a) u, l sinc(a) + d cos(a))``.
    """
    el = p.length
    h = p.rod_mass * el * float(E1(a))
    dh = p.rod_mass * el * float(E1.derivative_over_x(a))
    z = p.rod_mass * el * float(COSC(a))
    dz = p.rod_mass * el * float(COSC.derivative_over_x(a))
    s = np.asarray(p.disc_positions)
    u = s / el
    th = a * u
    h += p.disc_mass * float(np.sum(s * u * COSC(th)))
    dh += p.disc_mass * float(np.sum(s * u**3 * COSC.derivative_over_x(th)))
    z += p.disc_mass * float(np.sum(s * SINC(th)))
    dz += p.disc_mass * float(np.sum(s * u**2 * SINC.derivative_over_x(th)))
    if p.payload is not None:
        mh, d = p.payload.mass, p.payload.com_offset
        h += mh * (el * float(COSC(a)) + d * float(SINC(a)))
        dh += mh * (el * float(COSC.derivative_over_x(a)) + d * float(SINC.derivative_over_x(a)))
        z += mh * (el * float(SINC(a)) + d * np.cos(a))
        dz += mh * (el * float(SINC.derivative_over_x(a)) - d * float(SINC(a)))
    return GravityProfile(h, dh, z, dz)
