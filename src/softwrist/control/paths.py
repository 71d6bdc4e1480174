"""Two-dimensional references u_ref(t) = (ux, uy) in Cartesian curvature coordinates.

The curvature vector u = alpha (cos gamma, sin gamma) is regular at the straight pose, so a
path may pass through or start at alpha = 0 in any direction:

* :class:`LinePath`: a 1-D :class:`~softwrist.control.reference.Reference` alpha(t) along a fixed
  azimuth gamma (the paper's motions, and diagonals such as gamma = 45 deg);
* :class:`CirclePath`: circumduction. The wrist first bends to ``amplitude`` along gamma0 with a
  quintic move, then the azimuth turns with phase phi(t) whose rate ramps smoothly (quintic)
  from 0 to 2 pi f:

      u = a(t) (cos phi(t), sin phi(t)).

Every path returns u, u', u'' [rad, rad/s, rad/s^2] of shape (n, 2) for times of shape (n,).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from softwrist.control.reference import Reference
from softwrist.model.params import check_range

__all__ = ["CirclePath", "LinePath", "Path2D", "tip_direction_error"]

FloatArray = NDArray[np.float64]
Triple = tuple[FloatArray, FloatArray, FloatArray]


def _quintic(s: FloatArray) -> Triple:
    """Shape, first and second derivative of 10 s^3 - 15 s^4 + 6 s^5 on s clipped to [0, 1]."""
    c = np.clip(s, 0.0, 1.0)
    inside = (s > 0) & (s < 1)
    f = c**3 * (10 - 15 * c + 6 * c * c)
    d1 = np.where(inside, 30 * c * c * (1 - c) ** 2, 0.0)
    d2 = np.where(inside, 60 * c * (1 - c) * (1 - 2 * c), 0.0)
    return f, d1, d2


@dataclass(frozen=True, eq=False)
class LinePath:
    """alpha(t) of a 1-D reference along the azimuth ``gamma`` [rad] (module docstring)."""

    reference: Reference = field(default_factory=Reference)
    gamma: float = 0.0

    @property
    def final(self) -> FloatArray:
        """Final curvature (2,) [rad]."""
        return self.reference.final * np.array([math.cos(self.gamma), math.sin(self.gamma)])

    def __call__(self, t: ArrayLike) -> Triple:
        """u, u', u'' of shape (n, 2) at times t (n,) [s]."""
        tv = np.atleast_1d(np.asarray(t, dtype=float))
        a, ad = self.reference(tv)
        if self.reference.kind in ("quintic", "min-jerk"):  # exact: the polynomial's own
            r = self.reference
            _, _, d2 = _quintic((tv - r.t0) / r.duration)
            add = (r.target - r.start) * d2 / r.duration**2
        else:  # a central difference of the rate
            h = 1e-4
            add = (self.reference(tv + h)[1] - self.reference(tv - h)[1]) / (2 * h)
        e = np.array([math.cos(self.gamma), math.sin(self.gamma)])
        return np.outer(a, e), np.outer(ad, e), np.outer(add, e)


@dataclass(frozen=True, eq=False)
class CirclePath:
    """Circumduction at bending ``amplitude`` [rad] and ``frequency`` [Hz] (module docstring).

    Attributes
    ----------
    amplitude : float
        Bending angle of the circle [rad] (30 deg by default).
    frequency : float
        Turns per second once up to speed [Hz].
    gamma0 : float
        Azimuth where the circle starts [rad].
    move_time : float
        Duration of the initial bend from straight to ``amplitude`` [s].
    spin_up : float
        Duration of the ramp of the azimuth rate from 0 to 2 pi f [s].
    """

    amplitude: float = math.radians(30.0)
    frequency: float = 0.5
    gamma0: float = 0.0
    move_time: float = 1.3
    spin_up: float = 1.0

    def __post_init__(self) -> None:
        check_range("circle.amplitude", self.amplitude, 0.0, math.pi / 2, unit="rad")
        check_range("circle.frequency", self.frequency, 0.0, 20.0, unit="Hz")
        check_range("circle.move_time", self.move_time, 0.0, 100.0, low_open=True, unit="s")
        check_range("circle.spin_up", self.spin_up, 0.0, 100.0, low_open=True, unit="s")

    @property
    def steady_start(self) -> float:
        """Time from which the circle runs at full speed [s]."""
        return self.move_time + self.spin_up

    def __call__(self, t: ArrayLike) -> Triple:
        """u, u', u'' of shape (n, 2) at times t (n,) [s]."""
        tv = np.atleast_1d(np.asarray(t, dtype=float))
        f, d1, d2 = _quintic(tv / self.move_time)
        a, ad, add = (
            self.amplitude * f,
            self.amplitude * d1 / self.move_time,
            (self.amplitude * d2 / self.move_time**2),
        )
        w = 2 * math.pi * self.frequency
        tau = np.clip(tv - self.move_time, 0.0, None)
        s = tau / self.spin_up
        g, g1, _ = _quintic(s)
        # phi' = w g(s): its integral is w T (s^4 (5/2 - 3 s + s^2)) while ramping
        c = np.clip(s, 0.0, 1.0)
        ramp_int = self.spin_up * c**4 * (2.5 - 3 * c + c * c)
        phi = self.gamma0 + w * np.where(s < 1, ramp_int, self.spin_up / 2 + (tau - self.spin_up))
        dphi = w * g
        ddphi = w * g1 / self.spin_up
        cs, sn = np.cos(phi), np.sin(phi)
        e = np.column_stack([cs, sn])
        et = np.column_stack([-sn, cs])
        u = a[:, None] * e
        ud = ad[:, None] * e + (a * dphi)[:, None] * et
        udd = (add - a * dphi**2)[:, None] * e + (2 * ad * dphi + a * ddphi)[:, None] * et
        return u, ud, udd


Path2D = LinePath | CirclePath


def tip_direction_error(u: ArrayLike, u_ref: ArrayLike) -> FloatArray:
    """Angle between the true and the reference tip tangents [rad], shape (n,).

    The tip tangent of the constant-curvature section is (sin a cos g, sin a sin g, cos a)
    with u = a (cos g, sin g).
    """
    uu = np.atleast_2d(np.asarray(u, dtype=float))
    rr = np.atleast_2d(np.asarray(u_ref, dtype=float))

    def tangent(x: FloatArray) -> FloatArray:
        a = np.hypot(x[:, 0], x[:, 1])
        sinc = np.where(a > 0, np.sin(a) / np.where(a > 0, a, 1.0), 1.0)
        return np.column_stack([sinc * x[:, 0], sinc * x[:, 1], np.cos(a)])

    dot = np.clip(np.sum(tangent(uu) * tangent(rr), axis=1), -1.0, 1.0)
    cross = np.linalg.norm(np.cross(tangent(uu), tangent(rr)), axis=1)
    return np.asarray(np.arctan2(cross, dot), dtype=float)
