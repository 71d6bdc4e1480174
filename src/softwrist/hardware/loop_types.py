"""What the rig loop drives and reports: its protocols, settings, outcome and cycle record.

:class:`Rig`, :class:`FrameTracker` and a :class:`Commander` are what :class:`~.loop.RigLoop`
drives; :class:`LoopConfig` its settings; :class:`RunOutcome` how a run ended; :class:`Cycle` the
numbers of one cycle for its log row; :class:`LoopStop` and :func:`stop_cause` turn whatever
ended the run into the stop reason of the log and the screen.
"""

from __future__ import annotations

import math
import signal
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import NDArray

from softwrist.control.angle_estimator import AngleEstimate, EstimatorConfig
from softwrist.control.command import Frame
from softwrist.control.reference import Reference
from softwrist.errors import DeviceError
from softwrist.hardware.codec import OnboardStatus, StatusReply
from softwrist.hardware.safety import SafetyLimits, StopSignal
from softwrist.hardware.serial_link import LinkCounters, SerialLink
from softwrist.hardware.tracking import TrackResult
from softwrist.io.run_stats import TimingStats
from softwrist.model.actuation import StepperConfig, TendonSpringConfig
from softwrist.model.params import check_range
from softwrist.simulation.metrics import Metrics

if TYPE_CHECKING:
    from softwrist.hardware.loop import RigLoop

__all__ = [
    "Commander",
    "Cycle",
    "FrameTracker",
    "LoopConfig",
    "LoopStop",
    "Rig",
    "RunOutcome",
    "next_cycle",
    "one_line",
    "stop_cause",
]

Image = NDArray[np.uint8]
NAN = float("nan")


class Rig(Protocol):
    """What the loop drives: a serial link, a camera and (virtual rigs) the simulated world."""

    link: SerialLink

    def advance(self, t: float) -> None:
        """Bring the world to time ``t`` [s] (hardware: nothing)."""

    def frame(self, t: float) -> tuple[float, Image] | None:
        """The newest camera frame (time [s], image) that arrived by ``t``, once, or None."""

    def truth(self) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """True state (ux, uy, ux', uy') and tendon tensions [N], or None (hardware)."""


class FrameTracker(Protocol):
    """Anything with :meth:`ArcTracker.update`."""

    def update(self, image: Image, t: float = ...) -> TrackResult: ...


class Commander(Protocol):
    """Who commands the motors in :class:`~.loop.RigLoop`: the host's controller
    (:class:`~.host_commander.HostCommander`, host-side targets) or the board's
    (:class:`~.onboard.OnboardCommander`, on-board frames and references, protocol v3).

    The loop owns everything else (the clock, the camera and tracker, the estimator, the
    reference clamp, the supervisor, the log row and the safe stop); each method may set
    ``loop._stage`` to name the component at work for the stop reason.
    """

    def reset(self, loop: RigLoop) -> None:
        """Before the motors are enabled: start from ``loop.reference`` (already clamped)."""

    def start(self, loop: RigLoop) -> str:
        """After ENABLE: take control; the event text of the first row ("" for none)."""

    def command(self, loop: RigLoop, cyc: Cycle, frame: Frame | None) -> None:
        """One cycle's command, with the newest valid frame since the last cycle (or None):
        set ``cyc.targets`` [microsteps, shape (N_t,)], ``cyc.tensions`` [N], ``cyc.v``
        [rad/s^2] and their flags (``cyc.board`` if the board computed them); may raise
        :class:`LoopStop`. The supervisor then checks them."""

    def send(self, loop: RigLoop, cyc: Cycle) -> None:
        """After the supervisor passed ``cyc``: the host sends its targets; the board's report
        is checked for what only the board knows."""

    def follow(self, loop: RigLoop, reference: Reference) -> None:
        """A new reference during the run (already clamped; the ROS bridge's retarget)."""

    def host_targets(self, loop: RigLoop) -> None:
        """Before the safe stop's ramp: the device follows the host's targets, with
        ``loop._targets`` where the motors were last commanded."""


@dataclass(frozen=True)
class LoopConfig:
    """Settings of :class:`RigLoop` (SI units).

    Parameters
    ----------
    rate_hz : float
        Control (inner-loop and motor command) rate [Hz].
    duration_s : float
        Length of the run [s].
    gamma : float
        Azimuth of the bending plane [rad].
    pretension : float
        Tendon pretension of the safe stop [N].
    stepper, spring : StepperConfig, TendonSpringConfig
        Motors and tendons.
    estimator : EstimatorConfig
        The camera-angle filter.
    limits : SafetyLimits
        The safety supervisor's limits.
    """

    rate_hz: float = 100.0
    duration_s: float = 6.0
    gamma: float = 0.0
    pretension: float = 1.0
    stepper: StepperConfig = field(default_factory=StepperConfig)
    spring: TendonSpringConfig = field(default_factory=TendonSpringConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    limits: SafetyLimits = field(default_factory=SafetyLimits)

    def __post_init__(self) -> None:
        check_range("rate_hz", self.rate_hz, 1.0, 5000.0, unit="Hz")
        check_range("duration_s", self.duration_s, 0.0, 86400.0, low_open=True, unit="s")


@dataclass(frozen=True)
class RunOutcome:
    """How a run ended.

    Attributes
    ----------
    reason : str
        "completed", or why the safe stop was taken.
    cycles : int
        Control cycles run (the stop ramp included).
    t_stop : float
        Loop time of the stop decision [s].
    stop_monotonic : float
        ``time.monotonic()`` of the stop decision [s].
    disabled : bool
        The device confirmed the drivers disabled (its reply to DISABLE); False if the link
        was dead or the device did not answer (then its watchdog is relied on).
    frames, valid_frames : int
        Camera frames processed and those that were valid.
    timing : TimingStats
        Per-cycle timing.
    link : LinkCounters or None
        Serial traffic and error counts.
    ramped : bool
        The ramp to pretension was commanded to its end.
    stop_problem : str
        What went wrong in the safe stop ("" if nothing): why the ramp or the disable could not
        be commanded.
    log_error : str or None
        The log's first write or sync failure.
    warnings : tuple of str
        Warnings of the run (a target clamped to the bending limit).
    interrupted_by : int or None
        The signal that stopped the run (SIGINT for Ctrl-C), or None.
    metrics : Metrics or None
        The tracking metrics of the run's rows (the safe stop left out); None if no row.
    priority : str
        Whether the loop's scheduling priority was raised, and how
        (:class:`~.realtime.RealtimeGuard`).
    """

    reason: str
    cycles: int
    t_stop: float
    stop_monotonic: float
    disabled: bool
    frames: int
    valid_frames: int
    timing: TimingStats
    link: LinkCounters | None
    ramped: bool = False
    stop_problem: str = ""
    log_error: str | None = None
    warnings: tuple[str, ...] = ()
    interrupted_by: int | None = None
    metrics: Metrics | None = None
    priority: str = ""

    @property
    def completed(self) -> bool:
        """True if the run reached its end without a safe stop."""
        return self.reason == "completed"

    @property
    def watchdog_relied_on(self) -> bool:
        """True if the host could not confirm the disable (the device watchdog must act)."""
        return not self.disabled


class LoopStop(Exception):
    """Leave the cycle loop for the safe stop (the message is the stop reason)."""


def one_line(exc: BaseException) -> str:
    """The exception's message on one line, at most 300 characters (its type if empty)."""
    return " ".join(str(exc).split())[:300] or type(exc).__name__


def stop_cause(stage: str, exc: BaseException) -> tuple[str, int | None]:
    """The stop reason for an exception raised in ``stage``, and the signal if one."""
    if isinstance(exc, LoopStop):
        return str(exc), None
    if isinstance(exc, DeviceError):
        return f"device error: {exc}", None
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted (Ctrl-C)", int(signal.SIGINT)
    if isinstance(exc, StopSignal):
        return str(exc), exc.signum
    return f"{stage} failed: {type(exc).__name__}: {one_line(exc)}", None


@dataclass
class Cycle:
    """Numbers of one cycle of :class:`~.loop.RigLoop`, for the log row (SI units; NaN: none)."""

    t: float
    jitter: float = 0.0
    compute: float = 0.0
    track: TrackResult | None = None
    meas: float = NAN
    est: AngleEstimate | None = None
    v: float = 0.0
    solve_s: float = NAN
    qp_ok: bool = True
    tensions: NDArray[np.float64] | None = None
    targets: NDArray[np.float64] | None = None
    status: StatusReply | None = None
    board: OnboardStatus | None = None  #: the board's report when it commands the motors
    flags: int = 0
    event: str = ""


def next_cycle(k: int, now: float, dt: float, timing: TimingStats) -> int:
    """The index of the next cycle to run, ``k``, or later when the deadlines of cycles up to
    ``now`` [s] have already passed (an overrun of a full period ``dt`` [s]; counted in
    ``timing.skipped``)."""
    late = math.floor(now / dt)
    if late > k:
        timing.skipped += late - k
        return late
    return k
