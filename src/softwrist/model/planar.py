"""Planar reduction of the model at a fixed bending-plane azimuth (docs/model.md Section 5.2).

With gamma fixed and balanced out-of-plane tensions, the alpha equation is

    M(a) a'' + C(a) a'^2 + kb a + beta a' + G(a) = D F,     C(a) = M'(a) / 2,

where F is the net tension of the active tendons and D their moment arm. The moment arm is
defined by the minimum-norm tendon allocation, whose tension increments are proportional to
c_i = cos(gamma - phi_i): D = r sum c_i^2 / sum |c_i| (r / sqrt 2 for the wrist's diagonal
tendons at gamma = 0, as docs/model.md Section 4.2 derives).

The "paper-printed" variant evaluates the paper's printed M = (4 m2 l^2 K1 + 3 m2 K3 + 3 m3 K6)/3
and C = -(4 m2 l^2 K1')/6 + 3 m3 K6' with its polynomial fits (K6 including the paper's /2),
kept only to show what they cost.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from softwrist.model.dynamics import damping_coefficient
from softwrist.model.functions import K1, K2, PA2, PG2
from softwrist.model.inertia import gravity_profile, inertia_profile
from softwrist.model.params import PAPER_FITS, WristParams

FloatArray = NDArray[np.float64]

__all__ = [
    "KTerms",
    "PlanarTerms",
    "k_terms",
    "moment_arm",
    "paper_printed_polynomials",
    "planar_terms",
]


@dataclass(frozen=True)
class KTerms:
    """The paper's kinematic inertia functions at one bending angle (docs/model.md Sections 3, 6).

    Attributes
    ----------
    K1, dK1, K2 : float
        Backbone functions (dimensionless) and dK1/da [1 / rad].
    K6, dK6, K7 : float
        Disc sums sum |dP/da(s_j)|^2, its derivative, sum |dP/dg(s_j)|^2 [m^2, m^2 / rad].
    """

    K1: float
    dK1: float
    K2: float
    K6: float
    dK6: float
    K7: float


@dataclass(frozen=True)
class PlanarTerms:
    """Planar equation-of-motion terms at one bending angle.

    Attributes
    ----------
    alpha : float
        Bending angle [rad].
    M : float
        Inertia about alpha [kg m^2].
    C : float
        Coriolis coefficient, multiplies a'^2 [kg m^2 / rad].
    kb : float
        Bending stiffness [N m / rad].
    beta : float
        Viscous damping [N m s / rad].
    G : float
        Gravity moment along alpha [N m] (0 when gravity is off).
    D : float
        Moment arm of the net tension [m].
    """

    alpha: float
    M: float
    C: float
    kb: float
    beta: float
    G: float
    D: float

    @property
    def omega_n(self) -> float:
        """Natural frequency sqrt(kb / M) [rad / s]."""
        return math.sqrt(self.kb / self.M)


def _poly(coeffs: tuple[float, ...], a: float, scale: float = 1.0) -> tuple[float, float]:
    c = np.asarray(coeffs) * scale
    return float(np.polyval(c, a)), float(np.polyval(np.polyder(c), a))


def k_terms(p: WristParams, alpha: float) -> KTerms:
    """K1, K1', K2, K6, K6', K7 of the wrist at ``alpha`` (printed fits for "paper-printed")."""
    if p.variant == "paper-printed":
        k1, dk1 = _poly(PAPER_FITS["k1"], alpha)
        k6, dk6 = _poly(PAPER_FITS["k6"], alpha, 0.5)
        return KTerms(
            k1,
            dk1,
            _poly(PAPER_FITS["k2"], alpha)[0],
            k6,
            dk6,
            _poly(PAPER_FITS["k7"], alpha, 0.5)[0],
        )
    s = np.asarray(p.disc_positions)
    el = p.length
    th = alpha * s / el
    return KTerms(
        K1=float(K1(alpha)),
        dK1=float(K1.derivative(alpha)),
        K2=float(K2(alpha)),
        K6=float(np.sum(s**4 / el**2 * PA2(th))),
        dK6=float(np.sum(s**5 / el**3 * PA2.derivative(th))),
        K7=float(np.sum(s**4 * alpha**2 / el**2 * PG2(th))),
    )


def moment_arm(p: WristParams, gamma: float) -> float:
    """D(gamma) = r sum cos^2(gamma - phi_i) / sum |cos(gamma - phi_i)| [m]."""
    c = np.cos(gamma - np.asarray(p.tendons.angles))
    return p.tendons.radius * float(np.sum(c**2) / np.sum(np.abs(c)))


def _gravity_moment(p: WristParams, alpha: float, gamma: float) -> float:
    if not p.gravity_on:
        return 0.0
    gp = gravity_profile(p, alpha)
    e = np.array([math.cos(gamma), math.sin(gamma)])
    gxy = np.asarray(p.gravity[:2], dtype=float)
    # dV/da along u = a e: -(H'(a) a + H(a)) (g_xy . e) - Z'(a) g_z
    return -(
        (gp.dh_over_a * alpha**2 + gp.h) * float(gxy @ e) + gp.dz_over_a * alpha * p.gravity[2]
    )


def paper_printed_polynomials(p: WristParams, gamma: float = 0.0) -> tuple[FloatArray, FloatArray]:
    """The paper-printed planar M(a) and C(a) as polynomials (highest power first).

    ``M = (4 m2 l^2 K1 + 3 m2 K3 + 3 m3 K6) / 3`` and ``C = -(4 m2 l^2 K1') / 6 + 3 m3 K6'``
    with the printed fits (K6 including its /2) and K3 = r^2 sum cos^2(gamma - phi_i).
    """
    m2, el, m3 = p.tendons.mass, p.length, p.disc_mass
    k3 = p.tendons.radius**2 * float(np.sum(np.cos(gamma - np.asarray(p.tendons.angles)) ** 2))
    k1 = np.asarray(PAPER_FITS["k1"])
    k6 = 0.5 * np.asarray(PAPER_FITS["k6"])
    mass = np.polyadd(4 * m2 * el**2 * k1 / 3, m3 * k6)
    mass[-1] += m2 * k3
    cor = np.polyadd(-4 * m2 * el**2 * np.polyder(k1) / 6, 3 * m3 * np.polyder(k6))
    return np.asarray(mass, dtype=float), np.asarray(cor, dtype=float)


def planar_terms(p: WristParams, alpha: float, gamma: float = 0.0) -> PlanarTerms:
    """M, C, kb, beta, G and D of the planar model at bending angle ``alpha`` in plane ``gamma``.

    Parameters
    ----------
    p : WristParams
        The wrist; ``p.variant`` selects the consistent or the paper-printed terms.
    alpha : float
        Bending angle [rad].
    gamma : float
        Bending-plane azimuth [rad] (0 = ulnar).
    """
    cc = float(np.sum(np.cos(gamma - np.asarray(p.tendons.angles)) ** 2))
    sliding = p.tendons.mass * p.tendons.radius**2 * cc
    if p.variant == "paper-printed":
        pm, pc = paper_printed_polynomials(p, gamma)
        mass, cor = float(np.polyval(pm, alpha)), float(np.polyval(pc, alpha))
    else:
        ip = inertia_profile(p, alpha)
        mass, cor = ip.m + sliding, 0.5 * ip.dm
    return PlanarTerms(
        alpha=alpha,
        M=mass,
        C=cor,
        kb=p.stiffness,
        beta=damping_coefficient(p),
        G=_gravity_moment(p, alpha, gamma),
        D=moment_arm(p, gamma),
    )
