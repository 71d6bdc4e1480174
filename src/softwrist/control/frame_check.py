"""Whether the frames a design gets fit the camera it was designed for: warned once.

An observer's gains are designed for a camera: its frame rate and its noise. Frames that do not
fit those settings can make the loop diverge without any error (a 1 kHz design fed 30 Hz frames,
a 30 Hz design fed a frame every millisecond, a sensor assumed 100 times better than it is).
:class:`FrameCheck` collects, over blocks of ``window`` frames,

* the normalised innovation squared of each frame, ``nis_k = nu_k^T S_k^-1 nu_k`` with nu_k
  the frame's innovation (2,) [rad] and S_k (2, 2) [rad^2] the innovation covariance the
  observer assumes (its prior plus the frame's noise). With settings that fit, nis_k is
  chi-square with 2 degrees of freedom, whose median is 2 ln 2; the block's median over
  2 ln 2 estimates how many times larger the innovations' variance is than assumed (the median,
  not the mean, so that the model's error during a move, a few frames of a block, does not
  count as noise);
* the interval between the frames' exposure times [s]; the block's median against the design's
  period 1 / rate_hz (the median, so that dropped frames do not count).

A block whose variance ratio exceeds ``noise_ratio``, or whose frame interval is off the
design's period by more than the factor ``rate_ratio``, raises one
:class:`~softwrist.errors.MismatchWarning` (once per kind and per check) that says what to set.
A frame stream quieter than the design assumes only slows the observer, and is not warned of.
"""

from __future__ import annotations

import math
import warnings
from collections import deque

import numpy as np
from numpy.typing import NDArray

from softwrist.errors import MismatchWarning

__all__ = ["FrameCheck"]

FloatArray = NDArray[np.float64]
_CHI2_2_MEDIAN = 2.0 * math.log(2.0)  # median of a chi-square variable with 2 dof


class FrameCheck:
    """Once-only warnings for frames that do not fit the design (module docstring).

    Parameters
    ----------
    noise_std : float
        Camera noise the design assumes [rad].
    rate_hz : float
        Frame rate the design assumes [Hz].
    window : int
        Frames per block.
    noise_ratio : float
        Innovation variance, as a multiple of the assumed one, above which a block warns.
    rate_ratio : float
        Factor by which a block's median frame interval may differ from 1 / rate_hz.

    Attributes
    ----------
    variance_ratio : float
        The last full block's innovation variance over the assumed one (NaN before one).
    interval_ratio : float
        The last full block's median frame interval times rate_hz (NaN before one).
    innovation_std : float
        The last full block's innovation standard deviation per axis [rad], from the median of
        |nu_k|^2 (NaN before one).
    history : deque of (float, float)
        (variance_ratio, interval_ratio) of the last 1000 full blocks.
    """

    def __init__(
        self,
        noise_std: float,
        rate_hz: float,
        window: int = 30,
        noise_ratio: float = 25.0,
        rate_ratio: float = 1.5,
    ) -> None:
        self.noise_std = noise_std
        self.rate_hz = rate_hz
        self.window = window
        self.noise_ratio = noise_ratio
        self.rate_ratio = rate_ratio
        self.variance_ratio = math.nan
        self.interval_ratio = math.nan
        self.innovation_std = math.nan
        self.warned: set[str] = set()
        self.history: deque[tuple[float, float]] = deque(maxlen=1000)
        self.reset()

    def reset(self) -> None:
        """Start a new block (a new run); the warnings already given stay given."""
        self._nis: list[float] = []
        self._sq: list[float] = []
        self._intervals: list[float] = []
        self._last_exposure: float | None = None

    def add(self, t_exposure: float, innovation: FloatArray, s_cov: FloatArray) -> None:
        """One frame exposed at ``t_exposure`` [s] with its innovation (2,) [rad] and the
        innovation covariance (2, 2) [rad^2] the observer assumed for it."""
        x, y = float(innovation[0]), float(innovation[1])
        (a, b), (c, d) = np.asarray(s_cov, dtype=float).tolist()
        det = a * d - b * c
        if not (math.isfinite(x) and math.isfinite(y) and det > 0):
            return
        self._nis.append((d * x * x - (b + c) * x * y + a * y * y) / det)  # nu^T S^-1 nu
        self._sq.append(x * x + y * y)
        if self._last_exposure is not None and t_exposure > self._last_exposure:
            self._intervals.append(t_exposure - self._last_exposure)
        self._last_exposure = t_exposure
        if len(self._nis) >= self.window:
            self._close_block()

    def _close_block(self) -> None:
        self.variance_ratio = float(np.median(self._nis)) / _CHI2_2_MEDIAN
        self.innovation_std = math.sqrt(float(np.median(self._sq)) / _CHI2_2_MEDIAN)
        if self._intervals:
            self.interval_ratio = float(np.median(self._intervals)) * self.rate_hz
        self.history.append((self.variance_ratio, self.interval_ratio))
        self._nis.clear()
        self._sq.clear()
        self._intervals.clear()
        if self.variance_ratio > self.noise_ratio:
            self._warn_once(
                "noise",
                f"the frames' innovations are {self.variance_ratio:.3g} times the variance the "
                f"observer assumes (camera noise {self.noise_std:.2g} rad): its gains trust the "
                "frames too much and the loop may diverge; build the design with the camera's "
                f"noise (rig.sensor.noise_std, or ObserverSettings.noise_std about "
                f"{self.innovation_std:.2g} rad) or give each Frame its covariance (Frame.cov)",
            )
        ratio = self.interval_ratio
        if math.isfinite(ratio) and not 1 / self.rate_ratio <= ratio <= self.rate_ratio:
            self._warn_once(
                "rate",
                f"frames arrive at {self.rate_hz / ratio:.3g} Hz but the observer's gains are "
                f"designed for {self.rate_hz:.3g} Hz: the loop may diverge; build the design "
                "with the camera's rate (rig.sensor.rate_hz, or ObserverSettings.rate_hz)",
            )

    def _warn_once(self, kind: str, message: str) -> None:
        if kind in self.warned:
            return
        self.warned.add(kind)
        warnings.warn(message, MismatchWarning, stacklevel=5)  # at the caller of correct()
