"""State estimate (u, u') from delayed camera frames: a Kalman filter with latency compensation.

Each curvature axis is a double integrator driven by the model's acceleration a_k (the
controller's own prediction of u'' under its command) plus white acceleration noise of
spectral density q [rad^2 / s^3]:

    x = [u, u'],   x_{k+1} = F x_k + G a_k,   F = [[1, h], [0, 1]],   G = [h^2 / 2, h],
    P_{k+1} = F P_k F^T + q [[h^3 / 3, h^2 / 2], [h^2 / 2, h]].

Both axes have the same noise and timing, so they share one covariance P (2 x 2) and the
state is a (2, 2) array, one column per axis. The filter keeps two estimates:

* the *delayed* one, at the exposure time of the last frame, which each frame updates
  (innovation y = u_meas - u, gain K = P H^T / (H P H^T + r), H = [1, 0], r the noise
  variance) after propagating it to the frame's exposure time with the recorded
  accelerations;
* the *current* one, the delayed estimate propagated over the latency with the accelerations
  recorded since the exposure (replayed once per frame), then advanced every inner step.

With the exact model and exact measurements the prediction is exact and the innovations are
zero; a frame that never comes (dropped) simply leaves the prediction running.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from numpy.typing import NDArray

from softwrist.model.params import check_range

__all__ = ["LatencyKalman"]

FloatArray = NDArray[np.float64]


class LatencyKalman:
    """Delay-compensated Kalman filter of (u, u') per axis (module docstring).

    Parameters
    ----------
    Ts : float
        Inner-loop period [s] (the step of :meth:`predict`).
    accel_psd : float
        Spectral density q of the white acceleration noise [rad^2 / s^3]: the model's
        acceleration error the filter allows for (larger: faster, noisier).
    noise_std : float
        Camera noise per component [rad] (> 0; a floor of 1e-6 is used).
    """

    def __init__(self, Ts: float, accel_psd: float, noise_std: float) -> None:
        check_range("estimator.Ts", Ts, 0.0, 0.1, low_open=True, unit="s")
        check_range("estimator.accel_psd", accel_psd, 0.0, 1e12, low_open=True)
        self.Ts = Ts
        self.q = accel_psd
        self.r = max(noise_std, 1e-6) ** 2
        self.reset(np.zeros(2), np.zeros(2), 0.0)

    def reset(self, u: FloatArray, ud: FloatArray, t: float) -> None:
        """Start at (u, u') (2,) each, known exactly, at time ``t`` [s]."""
        self.x = np.vstack([u, ud]).astype(float)  # current estimate, (2, 2)
        self._xd = self.x.copy()  # delayed estimate at self._td
        self._td = t
        self._P = np.diag([self.r, self.r / self.Ts])
        self._hist: deque[tuple[float, FloatArray]] = deque()
        self.t = t

    @property
    def u(self) -> FloatArray:
        """Current curvature estimate (2,) [rad]."""
        return np.asarray(self.x[0], dtype=float)

    @property
    def ud(self) -> FloatArray:
        """Current rate estimate (2,) [rad/s]."""
        return np.asarray(self.x[1], dtype=float)

    @staticmethod
    def _advance(x: FloatArray, a: FloatArray, h: float) -> FloatArray:
        return np.vstack([x[0] + h * x[1] + 0.5 * h * h * a, x[1] + h * a])

    def _cov(self, P: FloatArray, h: float) -> FloatArray:
        F = np.array([[1.0, h], [0.0, 1.0]])
        Q = self.q * np.array([[h**3 / 3, h * h / 2], [h * h / 2, h]])
        return np.asarray(F @ P @ F.T + Q, dtype=float)

    def predict(self, t: float, accel: FloatArray) -> None:
        """Advance the current estimate from ``t`` [s] by ``Ts`` with the model's
        acceleration ``accel`` (2,) [rad/s^2] over that step (recorded for the replay)."""
        a = np.asarray(accel, dtype=float)
        self._hist.append((t, a))
        self.x = self._advance(self.x, a, self.Ts)
        self.t = t + self.Ts

    def _replay(self, x: FloatArray, t0: float, t1: float, P: FloatArray | None) -> FloatArray:
        """Propagate x (and P, in place of self._P) from t0 to t1 with the recorded a."""
        t = t0
        for tk, a in self._hist:
            end = tk + self.Ts
            if end <= t + 1e-12 or t >= t1 - 1e-12:
                continue
            h = min(end, t1) - t
            x = self._advance(x, a, h)
            if P is not None:
                P = self._cov(P, h)
            t += h
        if t < t1 - 1e-12:  # before the first recorded step: at rest, no acceleration
            x = self._advance(x, np.zeros(2), t1 - t)
            if P is not None:
                P = self._cov(P, t1 - t)
        if P is not None:
            self._P = P
        return x

    def correct(self, t_exposure: float, u_meas: FloatArray) -> None:
        """Fuse a frame exposed at ``t_exposure`` [s] measuring u (2,) [rad] (module doc)."""
        if t_exposure <= self._td:
            return
        xd = self._replay(self._xd, self._td, t_exposure, self._P)
        P = self._P
        k = P[:, 0] / (P[0, 0] + self.r)
        xd = xd + np.outer(k, np.asarray(u_meas, dtype=float) - xd[0])
        self._P = P - np.outer(k, P[0])
        self._xd, self._td = xd, t_exposure
        while self._hist and self._hist[0][0] + self.Ts <= t_exposure + 1e-12:
            self._hist.popleft()
        self.x = self._replay(xd, t_exposure, self.t, None)
