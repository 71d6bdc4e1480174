"""The real-time rig loop: camera, estimator, controller and motors at fixed rates.

Each cycle k starts at the scheduled time ``t_k = k / rate_hz`` of a :class:`Clock`:

1. the rig advances to t_k (the virtual plant integrates; hardware does nothing);
2. if a camera frame has arrived it is tracked (:class:`~.tracking.ArcTracker`) and the valid
   in-plane angle corrects the estimator (:class:`~.estimation.AngleEstimator`);
3. the controller's outer step runs when due (every ``controller.Ts``), with the reference
   preview; its inner loop gives the tendon tensions at the estimate;
4. tensions become motor targets by tendon displacement, ``q_i(u_est) + F_i / k_t``
   (:func:`~.safety.targets_for_tensions`); while the marker is lost they are held;
5. the safety supervisor checks everything, then the targets go out with
   :meth:`~.serial_link.SerialLink.send_targets` and the cycle is logged.

Any stop reason, a :class:`~softwrist.errors.DeviceError` or Ctrl-C leads to the safe stop
(ramp to pretension, disable); the end of the run does the same. Timing (period, jitter,
compute time excluding the virtual plant and renderer, deadline misses) is collected per cycle.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from softwrist.control.reference import Reference
from softwrist.errors import ConfigError, DeviceError
from softwrist.hardware.clock import Clock, RealTimeClock, SimulatedClock
from softwrist.hardware.codec import StatusReply
from softwrist.hardware.estimation import (
    AngleEstimate,
    AngleEstimator,
    EstimatorConfig,
    inplane_angle,
)
from softwrist.hardware.safety import (
    SafetyLimits,
    SafetySupervisor,
    pretension_steps,
    ramp_targets,
    targets_for_tensions,
)
from softwrist.hardware.serial_link import LinkCounters, SerialLink
from softwrist.hardware.tracking import TrackResult
from softwrist.io import rig_log
from softwrist.io.rig_log import RigLogWriter, TimingStats
from softwrist.model.actuation import StepperConfig, TendonSpringConfig, clip_steps
from softwrist.model.params import TendonParams, WristParams, check_range
from softwrist.simulation.closed_loop import PlanarController

__all__ = [
    "POSE_SOURCES",
    "Clock",
    "LoopConfig",
    "RealTimeClock",
    "Rig",
    "RigLoop",
    "RunOutcome",
    "SimulatedClock",
]

Image = NDArray[np.uint8]
POSE_SOURCES = ("reference", "predicted", "estimated")
POSE_MARGIN = 0.03  #: the displacement pose stays this far inside the bending limit [rad]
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
    pose_source : {"reference", "predicted", "estimated"}
        Pose at which the tendon length change q_i(u) of the displacement command is
        evaluated: the reference alpha_ref(t) (default), the outer loop's prediction
        ``a0 + a0' tau + v tau^2 / 2`` from the state it was given, or the current estimate.
        The tendons are stiff (k_t r^2 sum cos^2 is about twice kb), so they pull the wrist
        towards that pose: towards the lagging camera estimate ("estimated") the wrist
        barely follows a move; towards the reference they act as a position servo whose force
        is zero when the wrist is where the controller's tensions put it.
    """

    rate_hz: float = 100.0
    duration_s: float = 6.0
    gamma: float = 0.0
    pretension: float = 1.0
    stepper: StepperConfig = field(default_factory=StepperConfig)
    spring: TendonSpringConfig = field(default_factory=TendonSpringConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    limits: SafetyLimits = field(default_factory=SafetyLimits)
    pose_source: str = "reference"

    def __post_init__(self) -> None:
        if self.pose_source not in POSE_SOURCES:
            raise ConfigError(
                f"pose_source = {self.pose_source!r}; allowed: {', '.join(POSE_SOURCES)}"
            )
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
        The drivers were disabled at the end (False if the link was dead).
    frames, valid_frames : int
        Camera frames processed and those that were valid.
    timing : TimingStats
        Per-cycle timing.
    link : LinkCounters or None
        Serial traffic and error counts.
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

    @property
    def completed(self) -> bool:
        """True if the run reached its end without a safe stop."""
        return self.reason == "completed"


class _Stop(Exception):
    """Internal: leave the cycle loop for the safe stop."""


@dataclass
class _Cycle:
    """Numbers of one cycle, for the log."""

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
    flags: int = 0
    event: str = ""


class RigLoop:
    """The fixed-rate loop (module docstring).

    Parameters
    ----------
    rig : Rig
        Link, camera and world.
    tracker : FrameTracker
        Frame to (alpha, gamma), e.g. :class:`~.tracking.ArcTracker`.
    controller : PlanarController
        Outer step every ``controller.Ts`` and inner-loop tensions.
    model : WristParams
        The controller's wrist model (tendon layout).
    reference : Reference
        alpha_ref(t) [rad].
    config : LoopConfig
        Rates, limits and actuators.
    clock : Clock
        :class:`RealTimeClock` or :class:`SimulatedClock`.
    log : RigLogWriter, optional
        Per-cycle log.
    """

    def __init__(
        self,
        rig: Rig,
        tracker: FrameTracker,
        controller: PlanarController,
        model: WristParams,
        reference: Reference,
        config: LoopConfig,
        clock: Clock,
        log: RigLogWriter | None = None,
    ) -> None:
        self.rig, self.tracker, self.ctrl = rig, tracker, controller
        self.model, self.reference, self.config = model, reference, config
        self.clock, self.log = clock, log
        self.dt = 1.0 / config.rate_hz
        self.estimator = AngleEstimator(config.estimator)
        self.supervisor = SafetySupervisor(config.limits, config.stepper)
        self.e = np.array([math.cos(config.gamma), math.sin(config.gamma)])
        self.on_cycle: Callable[[RigLoop, float], None] | None = None  # test hook
        self._preview = int(getattr(getattr(controller, "settings", None), "p", 10))
        self._timing: list[tuple[float, float, float]] = []
        self._event = ""
        self.last_track: TrackResult | None = None  # the newest valid frame's tracking
        self._frames = self._valid = self._skipped = 0

    # -- the run ------------------------------------------------------------------------------

    def run(self) -> RunOutcome:
        """Enable the motors, run to the end or a stop, then do the safe stop."""
        self.clock.reset()
        self._reset_controller()
        self.estimator.reset(0.0)
        self._targets = pretension_steps(0.0, np.zeros(2), *self._act())
        self._next_outer, self._t_outer, self._v = 0.0, 0.0, 0.0
        self._x_outer = (0.0, 0.0)
        k, reason = 0, "completed"
        try:
            self.rig.link.enable()
            n = round(self.config.duration_s * self.config.rate_hz)
            while k < n:
                self._timed(k * self.dt, self._cycle)
                k = self._next_index(k + 1)
            k -= 1
        except _Stop as stop:
            reason = str(stop)
        except DeviceError as exc:
            reason = f"device error: {exc}"
        except KeyboardInterrupt:
            reason = "interrupted (Ctrl-C)"
        stop_t, stop_mono = self.clock.now(), time.monotonic()
        disabled = self._safe_stop((k + 1) * self.dt, reason)
        rows = np.array(self._timing, dtype=float).reshape(-1, 3)
        timing = TimingStats.from_cycles(rows[:, 0], rows[:, 1], rows[:, 2], self.dt, self._skipped)
        counters = self.rig.link.counters
        return RunOutcome(reason, len(self._timing), stop_t, stop_mono, disabled, self._frames,
                          self._valid, timing, counters)  # fmt: skip

    def _reset_controller(self) -> None:
        self.ctrl.reset(0.0, 0.0)

    def retarget(self, t: float, target: float) -> float:
        """Move to a new bending angle from the reference's value at ``t`` [s] (quintic, the
        reference's move time; from the bending limit less 0.03 rad if beyond it).

        For references that arrive during a run (the ROS bridge's ``~/alpha_ref``). Returns
        the target used [rad]; the log row of the cycle records it as an event.
        """
        bound = max(self.config.limits.alpha_max - POSE_MARGIN, 0.0)
        goal = min(max(float(target), -bound), bound)
        now = float(self.reference(t)[0])
        duration = self.reference.duration if self.reference.duration > 0 else 1.0
        self.reference = Reference(start=now, target=goal, t0=t, duration=duration)
        self._event = f"retarget {goal:.6f} rad"
        return goal

    def _next_index(self, k: int) -> int:
        """Skip the cycles whose deadline has already passed (an overrun of a full period)."""
        late = math.floor(self.clock.now() / self.dt)
        if late > k:
            self._skipped += late - k
            return late
        return k

    def _act(self) -> tuple[TendonParams, StepperConfig, TendonSpringConfig]:
        return self.model.tendons, self.config.stepper, self.config.spring

    def _timed(self, t_sched: float, work: Callable[[_Cycle], None]) -> None:
        self.clock.sleep_until(t_sched)
        start = self.clock.now()
        cyc = _Cycle(t=t_sched, jitter=start - t_sched)
        self.rig.advance(start)
        if self.on_cycle is not None:
            self.on_cycle(self, start)
        cyc.event, self._event = self._event, ""
        frame = self.rig.frame(start)
        w0 = time.perf_counter()
        try:
            if frame is not None:
                self._track(cyc, frame)
            work(cyc)
        finally:
            cyc.compute = time.perf_counter() - w0
            self._write(cyc)
            self._timing.append((start, cyc.jitter, cyc.compute))

    # -- one cycle ----------------------------------------------------------------------------

    def _track(self, cyc: _Cycle, frame: tuple[float, Image]) -> None:
        t_frame, image = frame
        res = self.tracker.update(image, t_frame)
        cyc.track, cyc.flags = res, cyc.flags | rig_log.FLAG_FRAME
        self._frames += 1
        if res.valid:
            self.last_track = res
            cyc.meas = inplane_angle(res.alpha, res.gamma, self.config.gamma)
            self.estimator.update(min(t_frame, cyc.t), cyc.meas)
            cyc.flags |= rig_log.FLAG_VALID
            self._valid += 1

    def _cycle(self, cyc: _Cycle) -> None:
        est = self.estimator.predict(cyc.t)
        cyc.est = est
        if est.holding:
            cyc.flags |= rig_log.FLAG_HOLD
            cyc.targets, cyc.v = self._targets.copy(), NAN
            cyc.tensions = np.full(self.model.tendons.count, NAN)
            check_t = np.zeros(self.model.tendons.count)
        else:
            self._control(cyc, est)
            assert cyc.tensions is not None
            check_t = cyc.tensions
        assert cyc.targets is not None
        v = 0.0 if est.holding else cyc.v
        age = min(est.age_s, cyc.t)  # before the first frame: the time since the start
        reason = self.supervisor.check(est.alpha, est.alpha_dot, v, check_t, cyc.targets, age)
        if reason is not None:
            raise _Stop(reason)
        self._send(cyc, cyc.targets)

    def _control(self, cyc: _Cycle, est: AngleEstimate) -> None:
        if cyc.t >= self._next_outer - 1e-9:
            future = cyc.t + self.ctrl.Ts * np.arange(1, self._preview + 1)
            ref, dref = self.reference(future)
            step = self.ctrl.step(cyc.t, est.alpha, est.alpha_dot, ref, dref)
            self._v, self._t_outer = float(step.v), cyc.t
            self._x_outer = (est.alpha, est.alpha_dot)
            self._next_outer = cyc.t + self.ctrl.Ts
            cyc.solve_s = float(getattr(step.mpc, "solve_time_s", NAN))
            cyc.qp_ok = bool(getattr(step.mpc, "ok", True))
            cyc.flags |= rig_log.FLAG_OUTER
        cyc.v = self._v
        alloc = self.ctrl.tensions(est.alpha, est.alpha_dot, cyc.t - self._t_outer)
        if not alloc.reachable:
            cyc.flags |= rig_log.FLAG_UNREACHABLE
        cyc.tensions = np.asarray(alloc.tensions, dtype=float)
        tau, (a0, ad0) = cyc.t - self._t_outer, self._x_outer
        pose = est.alpha
        if self.config.pose_source == "predicted":
            pose = a0 + ad0 * tau + 0.5 * self._v * tau * tau
        elif self.config.pose_source == "reference":
            pose = float(self.reference(cyc.t)[0])
        bound = max(self.config.limits.alpha_max - POSE_MARGIN, 0.0)
        pose = min(max(pose, -bound), bound)  # never pull the wrist beyond the bending limit
        cyc.targets = targets_for_tensions(cyc.tensions, pose * self.e, *self._act())

    def _send(self, cyc: _Cycle, targets: NDArray[np.float64]) -> None:
        steps = clip_steps(targets, self.config.stepper)
        cyc.status = self.rig.link.send_targets(steps)
        self._targets = steps.astype(float)
        if not cyc.flags & rig_log.FLAG_STOPPING:
            reason = self.supervisor.check_status(cyc.status)
            if reason is not None:
                raise _Stop(reason)

    # -- safe stop ----------------------------------------------------------------------------

    def _safe_stop(self, t0: float, reason: str) -> bool:
        """Ramp to pretension at the estimated pose, then disable; False if the link is dead."""
        if self.log is not None:
            self.log.flush()
        if not self.rig.link.is_open:
            return False
        alpha = self.estimator.predict(self.clock.now()).alpha
        goal = pretension_steps(self.config.pretension, alpha * self.e, *self._act())
        n = max(round(self.config.limits.ramp_s * self.config.rate_hz), 1)
        ramp = ramp_targets(self._targets, goal, n)
        try:
            for i, target in enumerate(ramp):

                def work(cyc: _Cycle, target: NDArray[np.float64] = target, i: int = i) -> None:
                    cyc.flags |= rig_log.FLAG_STOPPING
                    cyc.targets, cyc.event = target, (f"safe stop: {reason}" if i == 0 else "")
                    cyc.est = self.estimator.predict(cyc.t)
                    self._send(cyc, target)

                self._timed(t0 + i * self.dt, work)
            self.rig.link.disable()
            return True
        except (DeviceError, KeyboardInterrupt):
            self._try_disable()
            return False
        finally:
            if self.log is not None:
                self.log.flush()

    def _try_disable(self) -> None:
        if self.rig.link.is_open:
            try:
                self.rig.link.disable()
            except DeviceError:
                pass

    # -- log ----------------------------------------------------------------------------------

    def _write(self, cyc: _Cycle) -> None:
        if self.log is None:
            return
        n_t = self.model.tendons.count
        ref, dref = (float(x) for x in self.reference(cyc.t))
        truth = self.rig.truth()
        x, f_true = truth if truth is not None else (np.full(4, NAN), np.full(n_t, NAN))
        a = math.hypot(x[0], x[1])
        ad = float(self.e @ x[2:]) if a == 0 or math.isnan(a) else float(x[:2] @ x[2:]) / a
        tr, est, st = cyc.track, cyc.est, cyc.status
        values: list[object] = [cyc.t, ref, dref, float(self.e @ x[:2]), ad, x[0], x[1], cyc.meas,
            tr.gamma if tr else NAN, tr.reproj_px if tr else NAN,
            est.alpha if est else NAN, est.alpha_dot if est else NAN, cyc.v,
            *(cyc.tensions if cyc.tensions is not None else np.full(n_t, NAN)), *f_true,
            *(cyc.targets if cyc.targets is not None else np.full(4, NAN)),
            *(st.positions if st else (NAN,) * 4), cyc.flags, st.flags if st else -1,
            st.rx_errors if st else -1, cyc.jitter * 1e6, cyc.compute * 1e6, cyc.solve_s * 1e6,
            int(cyc.qp_ok), cyc.event]  # fmt: skip
        self.log.write(values)
