"""Safety supervision of the rig loop: limits, lost marker, NaN, and the safe stop.

Every cycle the loop hands its numbers to :meth:`SafetySupervisor.check`, which returns the
reason for a safe stop, or None:

* anything not finite (estimate, rate, virtual acceleration, tensions, motor targets);
* a commanded tension above ``tension_max`` [N] or a motor target outside the position limits
  (before clipping) [microsteps];
* the estimated bending angle beyond ``alpha_max`` [rad] (default pi/4);
* no valid marker frame for longer than ``lost_marker_timeout_s`` [s] (policy: the loop holds
  the motors in place while the marker is lost, then stops);
* a device status with the watchdog or the emergency stop latched, the drivers unexpectedly
  disabled, or a stall reported.

Every other failure of the loop (a serial failure, an exception in any component, a full
disk) and Ctrl-C, SIGTERM or SIGHUP (:func:`stop_signals` turns the latter two into
:class:`StopSignal`) end in the same safe stop: :func:`ramp_targets` moves the motors from their
last targets to the pretension targets at the estimated pose over ``ramp_s``, then the drivers
are disabled. When the link is dead, the device's own watchdog disables them.
"""

from __future__ import annotations

import math
import signal
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from types import FrameType

import numpy as np
from numpy.typing import ArrayLike, NDArray

from softwrist.errors import ConfigError
from softwrist.hardware.codec import StatusFlag, StatusReply
from softwrist.model.actuation import StepperConfig, TendonSpringConfig, tendon_travel
from softwrist.model.params import TendonParams, check_range
from softwrist.model.tendons import tendon_lengths_from_curvature

__all__ = [
    "SafetyLimits",
    "SafetySupervisor",
    "StopSignal",
    "StopSignals",
    "pretension_steps",
    "ramp_targets",
    "stop_signals",
    "targets_for_tensions",
]

FloatArray = NDArray[np.float64]
STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)


class StopSignal(BaseException):
    """A signal asking the program to stop (SIGTERM, SIGHUP): handled as Ctrl-C is.

    A BaseException, like KeyboardInterrupt, so that ``except Exception`` does not swallow it.

    Parameters
    ----------
    signum : int
        The signal number (the conventional exit status is 128 + signum).
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = int(signum)

    def __str__(self) -> str:
        return f"interrupted ({signal.Signals(self.signum).name})"


class StopSignals:
    """SIGTERM and SIGHUP raise :class:`StopSignal` in the main thread (as SIGINT raises
    KeyboardInterrupt) between :meth:`install` and :meth:`restore`; after :meth:`defer` these
    three only record the signal in :attr:`pending` (for the clean-up after a safe stop).
    """

    def __init__(self, signals: tuple[int, ...] = STOP_SIGNALS) -> None:
        self.signals = signals
        self.pending: int | None = None
        self._previous: dict[int, object] = {}

    def _raise(self, signum: int, frame: FrameType | None) -> None:
        raise StopSignal(signum)

    def _record(self, signum: int, frame: FrameType | None) -> None:
        self.pending = self.pending or signum

    def install(self) -> None:
        """Handle the signals by raising :class:`StopSignal`."""
        for s in (*self.signals, signal.SIGINT):
            self._previous.setdefault(s, signal.getsignal(s))
        for s in self.signals:
            signal.signal(s, self._raise)

    def defer(self) -> None:
        """From now on only record SIGINT and the signals."""
        for s in (*self.signals, signal.SIGINT):
            signal.signal(s, self._record)

    def restore(self) -> None:
        """Put the previous handlers back."""
        for s, h in self._previous.items():
            signal.signal(s, h)  # type: ignore[arg-type]
        self._previous.clear()


@contextmanager
def stop_signals(signals: tuple[int, ...] = STOP_SIGNALS) -> Iterator[StopSignals]:
    """A :class:`StopSignals` installed for the block, restored after it."""
    guard = StopSignals(signals)
    guard.install()
    try:
        yield guard
    finally:
        guard.restore()


@dataclass(frozen=True)
class SafetyLimits:
    """Limits of the safety supervisor.

    Parameters
    ----------
    alpha_max : float
        Largest allowed |alpha| [rad] (default pi/4).
    tension_max : float
        Largest allowed commanded tension [N].
    lost_marker_timeout_s : float
        Longest time without a valid marker frame before a safe stop [s] (inf: hold forever).
    ramp_s : float
        Duration of the ramp to pretension at a safe stop [s], >= 0.
    """

    alpha_max: float = math.pi / 4
    tension_max: float = 30.0
    lost_marker_timeout_s: float = 0.5
    ramp_s: float = 0.2

    def __post_init__(self) -> None:
        check_range("alpha_max", self.alpha_max, 0.0, math.pi / 2, low_open=True, unit="rad")
        check_range("tension_max", self.tension_max, 0.0, 1e4, low_open=True, unit="N")
        if not self.lost_marker_timeout_s > 0:  # inf is allowed (hold forever)
            raise ConfigError(
                f"lost_marker_timeout_s = {self.lost_marker_timeout_s!r} s must be > 0"
            )
        check_range("ramp_s", self.ramp_s, 0.0, 10.0, unit="s")


def targets_for_tensions(
    tensions: ArrayLike,
    u: ArrayLike,
    tendons: TendonParams,
    stepper: StepperConfig,
    spring: TendonSpringConfig,
) -> FloatArray:
    """Motor targets (unrounded, unclipped) for tensions at curvature ``u`` [microsteps].

    ``steps_i = (q_i(u) + F_i / k_t) * steps_per_metre``: the geometric length change of the
    tendon at the (estimated) pose plus the stretch of the series-elastic tendon.

    Parameters
    ----------
    tensions : array_like, shape (N_t,)
        Commanded tensions [N] (negative values are treated as 0).
    u : array_like, shape (2,)
        Curvature (ux, uy) [rad] at which the tendon paths are evaluated.
    tendons : TendonParams
        Tendon layout.
    stepper, spring : StepperConfig, TendonSpringConfig
        Actuator and tendon stiffness.

    Returns
    -------
    numpy.ndarray, shape (N_t,)
        Motor positions [microsteps], NaN where a tension is NaN.
    """
    uu = np.asarray(u, dtype=float)
    q = tendon_lengths_from_curvature(uu[0], uu[1], tendons)
    f = np.maximum(np.asarray(tensions, dtype=float), 0.0)
    travel = tendon_travel(f, q, spring.k_t_n_per_m)
    return np.asarray(travel * stepper.steps_per_metre, dtype=float)


def pretension_steps(
    pretension: float,
    u: ArrayLike,
    tendons: TendonParams,
    stepper: StepperConfig,
    spring: TendonSpringConfig,
) -> FloatArray:
    """Motor targets that give every tendon ``pretension`` [N] at curvature ``u`` [rad]."""
    return targets_for_tensions(np.full(tendons.count, pretension), u, tendons, stepper, spring)


def ramp_targets(start: ArrayLike, end: ArrayLike, n: int) -> list[FloatArray]:
    """``n`` evenly spaced targets from ``start`` (exclusive) to ``end`` (inclusive), (4,) each.

    Non-finite start values are replaced by the end values (nothing to ramp from).
    """
    a = np.asarray(start, dtype=float)
    b = np.asarray(end, dtype=float)
    a = np.where(np.isfinite(a), a, b)
    n = max(int(n), 1)
    return [a + (b - a) * (k / n) for k in range(1, n + 1)]


class SafetySupervisor:
    """Check each cycle's numbers against :class:`SafetyLimits` (module docstring).

    Parameters
    ----------
    limits : SafetyLimits
        The limits.
    stepper : StepperConfig
        Motor position limits [microsteps].
    """

    def __init__(self, limits: SafetyLimits, stepper: StepperConfig) -> None:
        self.limits = limits
        self.stepper = stepper

    def check(
        self,
        alpha: float,
        alpha_dot: float,
        v: float,
        tensions: ArrayLike,
        targets: ArrayLike,
        marker_age_s: float,
    ) -> str | None:
        """The reason for a safe stop, or None if every check passes.

        Parameters
        ----------
        alpha, alpha_dot : float
            Estimated in-plane angle [rad] and rate [rad / s].
        v : float
            Virtual acceleration of the outer loop [rad / s^2].
        tensions : array_like, shape (N_t,)
            Commanded tensions [N].
        targets : array_like, shape (4,)
            Motor targets before clipping [microsteps].
        marker_age_s : float
            Time since the last valid marker frame [s].
        """
        f = np.asarray(tensions, dtype=float)
        s = np.asarray(targets, dtype=float)
        values = np.concatenate([[alpha, alpha_dot, v], f, s])
        if not np.all(np.isfinite(values)):
            return "non-finite value (NaN) in the estimate, command or targets"
        lim = self.limits
        if abs(alpha) > lim.alpha_max:
            return f"bending limit: |alpha| = {abs(alpha):.4f} rad > {lim.alpha_max:.4f} rad"
        if float(np.max(f, initial=0.0)) > lim.tension_max:
            return f"tension limit: {float(np.max(f)):.2f} N > {lim.tension_max:.2f} N"
        lo, hi = self.stepper.min_position_steps, self.stepper.max_position_steps
        if np.any(s < lo) or np.any(s > hi):
            return f"motor limit: targets {np.rint(s).astype(int).tolist()} outside [{lo}, {hi}]"
        if marker_age_s > lim.lost_marker_timeout_s:
            return (
                f"marker lost for {marker_age_s:.3f} s > {lim.lost_marker_timeout_s:.3f} s "
                "(held, then stopped)"
            )
        return None

    @staticmethod
    def check_status(status: StatusReply) -> str | None:
        """The reason for a safe stop found in a device status, or None."""
        flags = StatusFlag(status.flags)
        if flags & StatusFlag.WATCHDOG:
            return "device watchdog disabled the motors"
        if flags & StatusFlag.ESTOP:
            return "device emergency stop latched"
        if flags & StatusFlag.STALLED:
            return "device reported a motor stall"
        if not flags & StatusFlag.ENABLED:
            return "device drivers disabled unexpectedly"
        return None
