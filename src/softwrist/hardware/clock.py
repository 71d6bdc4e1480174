"""Time sources of the rig loop: wall time, simulated time as fast as it can, or simulated time
whose deadlines are missed on purpose (:class:`LateClock`, the loop under load in a test)."""

from __future__ import annotations

import math
import time
from typing import Protocol

import numpy as np

__all__ = ["Clock", "LateClock", "RealTimeClock", "SimulatedClock"]


class Clock(Protocol):
    """Time source of the loop [s since :meth:`reset`]."""

    realtime: bool

    def reset(self) -> None: ...

    def now(self) -> float: ...

    def sleep_until(self, t: float) -> None: ...


class RealTimeClock:
    """Wall time from ``time.monotonic``; :meth:`sleep_until` sleeps to the deadline."""

    realtime = True

    def __init__(self) -> None:
        self._t0 = time.monotonic()

    def reset(self) -> None:
        """Make now() zero."""
        self._t0 = time.monotonic()

    def now(self) -> float:
        """Seconds since :meth:`reset`."""
        return time.monotonic() - self._t0

    def sleep_until(self, t: float) -> None:
        """Return at (or just after) time ``t``; at once if it has passed."""
        while (left := t - self.now()) > 0.0:
            time.sleep(left)


class SimulatedClock:
    """Simulated time, "as fast as it can": :meth:`sleep_until` jumps to the deadline."""

    realtime = False

    def __init__(self) -> None:
        self.t = 0.0

    def reset(self) -> None:
        """Make now() zero."""
        self.t = 0.0

    def now(self) -> float:
        """The simulated time [s]."""
        return self.t

    def sleep_until(self, t: float) -> None:
        """Advance to ``t`` [s] (never backwards)."""
        self.t = max(self.t, t)


class LateClock(SimulatedClock):
    """Simulated time in which the loop's cycles start late on purpose (a loaded machine whose
    outcome does not depend on the machine).

    Each :meth:`sleep_until` jumps to its deadline and then, with probability ``late_fraction``,
    past it by a uniform fraction in [``lateness[0]``, ``lateness[1]``) of ``period``; every
    ``burst_every``-th call (0: never) it returns ``burst + 1.25`` periods late, so that the
    loop skips the ``burst`` cycles after it.

    Parameters
    ----------
    period : float
        The loop's period [s].
    late_fraction : float
        Share of the cycles that start late, in [0, 1].
    lateness : tuple of float
        Range of a late start, in periods (below 1: late, no cycle skipped).
    burst_every : int
        Calls between bursts of skipped cycles (0: no bursts).
    burst : int
        Cycles skipped by a burst.
    seed : int
        Seed of the draws.
    """

    def __init__(
        self,
        period: float,
        late_fraction: float = 0.0,
        lateness: tuple[float, float] = (0.1, 0.95),
        burst_every: int = 0,
        burst: int = 5,
        seed: int = 0,
    ) -> None:
        if not (0.0 <= late_fraction <= 1.0 and period > 0 and 0 <= lateness[0] <= lateness[1]):
            raise ValueError("LateClock: period > 0, late_fraction in [0, 1], 0 <= lateness")
        super().__init__()
        self.period, self.late_fraction, self.lateness = period, late_fraction, lateness
        self.burst_every, self.burst, self.seed = burst_every, burst, seed
        self.reset()

    def reset(self) -> None:
        """Make now() zero and restart the draws."""
        super().reset()
        self._rng = np.random.default_rng(self.seed)
        self.calls = self.late = 0

    def sleep_until(self, t: float) -> None:
        """Advance to ``t`` [s], then (perhaps) past it (class docstring)."""
        super().sleep_until(t)
        self.calls += 1
        if self.burst_every > 0 and self.calls % self.burst_every == 0:
            self.t += (self.burst + 1.25) * self.period
            self.late += 1
        elif self._rng.random() < self.late_fraction:
            lo, hi = self.lateness
            self.t += float(self._rng.uniform(lo, hi)) * self.period
            self.late += 1
        if not math.isfinite(self.t):
            raise ValueError("LateClock: time is not finite")
