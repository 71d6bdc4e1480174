"""The rig's state estimator: in-plane bending angle and rate from camera angles.

The camera delivers the bending angles (alpha, gamma) of the tip marker at about 30 Hz; the
controller runs faster and needs (alpha, alpha'). :class:`AngleEstimator` is a two-state Kalman
filter on the in-plane angle ``a = alpha cos(gamma - gamma_plane)`` (the projection of the
curvature vector u = alpha (cos gamma, sin gamma) on the bending plane) with the
white-noise-acceleration model

    x = [a, a'],   x(t + h) = [[1, h], [0, 1]] x(t) + w,
    Q(h) = q [[h^3 / 3, h^2 / 2], [h^2 / 2, h]],   z = a + n,  n ~ N(0, r^2),

predicted at every control cycle and corrected at every valid frame. A flagged (invalid) frame
is not used: the filter coasts on its velocity for ``coast_s`` after the last valid frame and
then holds the angle with zero rate (:attr:`AngleEstimator.holding`), so a lost marker never
makes the estimate run away.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from softwrist.model.params import check_range

__all__ = ["AngleEstimate", "AngleEstimator", "EstimatorConfig", "inplane_angle"]

FloatArray = NDArray[np.float64]


def inplane_angle(alpha: float, gamma: float, gamma_plane: float) -> float:
    """Signed in-plane bending angle ``alpha cos(gamma - gamma_plane)`` [rad]."""
    return alpha * math.cos(gamma - gamma_plane)


@dataclass(frozen=True)
class EstimatorConfig:
    """Settings of :class:`AngleEstimator`.

    Parameters
    ----------
    accel_psd : float
        Spectral density q of the white acceleration [rad^2 / s^3], > 0. Larger follows fast
        moves with less lag and more noise.
    meas_std : float
        Standard deviation r of a camera angle [rad], > 0 (the corner fit: about 1e-3).
    coast_s : float
        After the last valid frame, predict with the estimated rate for this long [s], then
        hold the angle with zero rate.
    max_gap_s : float
        A valid frame arriving after a gap longer than this re-initialises the filter [s].
    """

    accel_psd: float = 400.0
    meas_std: float = 2e-3
    coast_s: float = 0.07
    max_gap_s: float = 0.5

    def __post_init__(self) -> None:
        check_range("accel_psd", self.accel_psd, 0.0, 1e9, low_open=True, unit="rad^2/s^3")
        check_range("meas_std", self.meas_std, 0.0, 1.0, low_open=True, unit="rad")
        check_range("coast_s", self.coast_s, 0.0, 10.0, unit="s")
        check_range("max_gap_s", self.max_gap_s, 0.0, 3600.0, low_open=True, unit="s")


@dataclass(frozen=True)
class AngleEstimate:
    """The estimate at one time.

    Attributes
    ----------
    t : float
        Time of the estimate [s].
    alpha, alpha_dot : float
        In-plane bending angle [rad] and rate [rad / s].
    holding : bool
        No valid frame for longer than ``coast_s``: the angle is held, the rate is 0.
    age_s : float
        Time since the last valid frame [s] (inf before the first one).
    """

    t: float
    alpha: float
    alpha_dot: float
    holding: bool
    age_s: float


class AngleEstimator:
    """Kalman filter of the in-plane angle (module docstring).

    Parameters
    ----------
    config : EstimatorConfig
        Noise model and hold policy.
    alpha0 : float
        Initial angle [rad] (the wrist starts straight: 0).
    """

    def __init__(self, config: EstimatorConfig, alpha0: float = 0.0) -> None:
        self.config = config
        self.reset(alpha0)

    def reset(self, alpha0: float = 0.0, t: float = 0.0) -> None:
        """Restart at angle ``alpha0`` [rad], rate 0, at time ``t`` [s], with no frame yet."""
        self._x = np.array([float(alpha0), 0.0])
        self._p = np.diag([0.05**2, 1.0])
        self._t = float(t)
        self._t_valid = -math.inf
        self.updates = 0
        self.rejected = 0

    def _propagate(self, t: float) -> None:
        h = t - self._t
        if h <= 0.0:
            return
        f = np.array([[1.0, h], [0.0, 1.0]])
        q = self.config.accel_psd * np.array([[h**3 / 3, h**2 / 2], [h**2 / 2, h]])
        self._x = f @ self._x
        self._p = f @ self._p @ f.T + q
        self._t = t

    def update(self, t: float, alpha: float) -> None:
        """Correct with a valid in-plane angle ``alpha`` [rad] measured at time ``t`` [s].

        A non-finite angle or one older than the filter's time is rejected (counted).
        """
        if not math.isfinite(alpha) or t < self._t - 1e-9:
            self.rejected += 1
            return
        if t - self._t_valid > self.config.max_gap_s:
            self._x = np.array([alpha, 0.0])
            self._p = np.diag([self.config.meas_std**2, 1.0])
            self._t = t
        else:
            self._propagate(t)
            s = self._p[0, 0] + self.config.meas_std**2
            k = self._p[:, 0] / s
            self._x = self._x + k * (alpha - self._x[0])
            self._p = self._p - np.outer(k, self._p[0, :])
        self._t_valid = t
        self.updates += 1

    def predict(self, t: float) -> AngleEstimate:
        """The estimate at time ``t`` [s] >= the last update (the state is not changed)."""
        age = t - self._t_valid
        h = max(t - self._t, 0.0)
        if age > self.config.coast_s:
            hold_h = max(self._t_valid + self.config.coast_s - self._t, 0.0)
            if not math.isfinite(hold_h):
                hold_h = 0.0
            a = float(self._x[0] + self._x[1] * min(hold_h, h))
            return AngleEstimate(t, a, 0.0, True, age)
        return AngleEstimate(t, float(self._x[0] + self._x[1] * h), float(self._x[1]), False, age)

    @property
    def covariance(self) -> FloatArray:
        """Covariance of [alpha, alpha'] at the last update, shape (2, 2)."""
        return self._p.copy()
