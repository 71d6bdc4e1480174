"""The real-time rig loop: camera, estimator, commander and motors at fixed rates.

One loop for both places the controller can run; a :class:`~.loop_types.Commander` says which:
:class:`~.host_commander.HostCommander` (host-side targets: the host runs the controller) or
:class:`~.onboard.OnboardCommander` (the board runs it, protocol version 3: the host sends the
tracked frames and the reference). Each cycle k starts at the scheduled time
``t_k = k / rate_hz`` of a :class:`Clock`:

1. the rig advances to t_k (the virtual plant integrates; hardware does nothing);
2. if a camera frame has arrived it is tracked (:class:`~.tracking.ArcTracker`); a valid one
   corrects the loop's in-plane estimator
   (:class:`~softwrist.control.angle_estimator.AngleEstimator`, for the safety limits and the
   hold policy) and becomes the newest :class:`~softwrist.control.command.Frame`;
3. the commander turns it into the cycle's motor targets and tensions (the host's controller
   stepped with it, its targets held while the marker is lost; or the frame sent to the board
   as ``$C``, ``$G`` without one, and the board's ``$O`` report);
4. the safety supervisor checks the estimate and the commands, the commander sends the
   targets (host) or checks what only the board reports (on-board), and the cycle is logged:
   one row format for both (:func:`~softwrist.io.rig_log.log_columns`).

Anything that ends the run leads to the one safe stop (:mod:`.safe_stop`: the device back to
host targets, the ramp to pretension, the disable), whichever the commander: a stop reason of
the supervisor, a :class:`~softwrist.errors.DeviceError` (a lost link), an exception raised by
any component (rig, ``on_cycle`` hook, camera, tracker, estimator, controller, log), a log that
cannot be written (a full disk, a write error), Ctrl-C or a :class:`~.safety.StopSignal`; the
end of the run does the same.
The stop and its cause are the event of a log row, and a last row says whether the device
confirmed the motors disabled; when the host cannot command the ramp or the disable (link dead,
device stalled), that row says so and the device's watchdog is relied on. A target beyond the
bending limit less :data:`POSE_MARGIN` is clamped to it with a warning
(:attr:`RunOutcome.warnings`).

Timing (period, jitter, compute time excluding the virtual plant and renderer, deadline misses)
and the tracking metrics are accumulated per cycle in fixed memory (:mod:`~softwrist.io.run_stats`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from softwrist.control.angle_estimator import (
    AngleEstimate,
    AngleEstimator,
    inplane_angle,
)
from softwrist.control.command import Frame, PathLike
from softwrist.control.reference import Reference
from softwrist.hardware.clock import Clock, RealTimeClock, SimulatedClock
from softwrist.hardware.loop_types import (
    Commander,
    Cycle,
    FrameTracker,
    LoopConfig,
    LoopStop,
    Rig,
    RunOutcome,
    next_cycle,
    stop_cause,
)
from softwrist.hardware.realtime import RealtimeGuard
from softwrist.hardware.safe_stop import SafeStop
from softwrist.hardware.safety import (
    SafetySupervisor,
    StopSignal,
    pretension_steps,
)
from softwrist.hardware.tracking import TrackResult
from softwrist.hardware.tracking_worker import TrackingWorker
from softwrist.io import rig_log
from softwrist.io.logs import tendon_order
from softwrist.io.rig_log import RigLogWriter, log_columns
from softwrist.io.run_stats import RunMetrics, TimingStats
from softwrist.model.actuation import StepperConfig, TendonSpringConfig, clip_steps
from softwrist.model.params import TendonParams, WristParams

__all__ = [
    "Clock",
    "Commander",
    "LoopConfig",
    "RealTimeClock",
    "Rig",
    "RigLoop",
    "RunOutcome",
    "SimulatedClock",
]

Image = NDArray[np.uint8]
POSE_MARGIN = 0.03  #: the displacement pose stays this far inside the bending limit [rad]
NAN = float("nan")


class RigLoop(SafeStop):
    """The fixed-rate loop (module docstring).

    Parameters
    ----------
    rig : Rig
        Link, camera and world.
    tracker : FrameTracker
        Frame to (alpha, gamma), e.g. :class:`~.tracking.ArcTracker`.
    commander : Commander
        Who commands the motors: :class:`~.host_commander.HostCommander` (the host's
        controller) or :class:`~.onboard.OnboardCommander` (the board's).
    model : WristParams
        The controller's wrist model (tendon layout).
    reference : Reference
        alpha_ref(t) [rad] (clamped to the bending limit less :data:`POSE_MARGIN`).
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
        commander: Commander,
        model: WristParams,
        reference: Reference,
        config: LoopConfig,
        clock: Clock,
        log: RigLogWriter | None = None,
    ) -> None:
        self.rig, self.tracker, self.commander = rig, tracker, commander
        self._frame: Frame | None = None  # the newest valid frame since the last cycle
        self.model, self.reference, self.config = model, reference, config
        self.clock, self.log = clock, log
        self.dt = 1.0 / config.rate_hz
        self.estimator = AngleEstimator(config.estimator)
        self.supervisor = SafetySupervisor(config.limits, config.stepper)
        self.e = np.array([math.cos(config.gamma), math.sin(config.gamma)])
        self.on_cycle: Callable[[RigLoop, float], None] | None = None  # the ROS bridge's hook
        #: a live 2-D path (``hardware/live_sources.py``) the host's controller follows instead
        #: of ``reference``; the log's alpha_ref is then its in-plane value
        self.live: PathLike | None = None
        self.progress: Callable[[float], None] | None = None  # called with t [s] every 0.5 s
        self.timing = TimingStats(self.dt)
        self._event = ""
        self._stage = "loop"  # the component at work, for the stop reason
        self.last_track: TrackResult | None = None  # the newest valid frame's tracking
        self._frames = self._valid = 0
        self.warnings: list[str] = []
        self._log_failed = False
        self._worker: TrackingWorker | None = None  # real time: tracking off the loop's thread
        self._alpha_ok = 0.0  # the last finite estimate [rad] (the safe stop's pose)

    # -- the run ------------------------------------------------------------------------------

    def run(self) -> RunOutcome:
        """Enable the motors, run to the end or a stop, then do the safe stop."""
        self.clock.reset()
        self.timing = TimingStats(self.dt)
        self.warnings, self._log_failed = [], False
        self.reference = self._within_limit(self.reference)
        self.metrics = RunMetrics(log_columns(self.model.tendons.labels), self.model.tendons.labels,
                                  self.reference.t0)  # fmt: skip
        self._stage = "controller"
        self._frames = self._valid = 0
        self._alpha_ok = 0.0
        k, reason, signum = 0, "completed", None
        realtime = self.clock.realtime
        with RealtimeGuard(realtime) as guard:
            self._worker = TrackingWorker(self.tracker) if realtime else None
            try:
                self._reset_commander()
                self.estimator.reset(0.0)
                self._targets = pretension_steps(0.0, np.zeros(2), *self._act())
                self._tensions = np.full(self.model.tendons.count, self.config.pretension)
                self._stage = "link"
                self.rig.link.enable()
                started = self.commander.start(self)
                self._event = "; ".join(e for e in (started, self._event) if e)
                n = round(self.config.duration_s * self.config.rate_hz)
                every = max(round(0.5 * self.config.rate_hz), 1)
                while k < n:
                    self._timed(k * self.dt, self._cycle)
                    if self.progress is not None and k % every == 0:
                        self.progress(k * self.dt)
                    k = self._next_index(k + 1)
                    guard.idle(k * self.dt - self.clock.now())
                k -= 1
            except (Exception, KeyboardInterrupt, StopSignal) as exc:
                reason, signum = stop_cause(self._stage, exc)
            stop_t, stop_mono = self.clock.now(), time.monotonic()
            ramped, disabled, problem = self._safe_stop((k + 1) * self.dt, reason)
        if self._worker is not None:
            self._worker.close()
            self._worker = None
        return RunOutcome(reason, self.timing.cycles, stop_t, stop_mono, disabled, self._frames,
                          self._valid, self.timing, self.rig.link.counters, ramped, problem,
                          self.log.error if self.log is not None else None, tuple(self.warnings),
                          signum, self.metrics.metrics() if self.metrics.n else None,
                          guard.priority)  # fmt: skip

    def _within_limit(self, ref: Reference) -> Reference:
        """``ref`` with its target (table: its values) clamped to the bending limit less
        :data:`POSE_MARGIN`; a warning if that changed it."""
        bound = max(self.config.limits.alpha_max - POSE_MARGIN, 0.0)
        values = np.clip(np.asarray(ref.values, dtype=float), -bound, bound)
        target = min(max(ref.target, -bound), bound)
        if ref.kind == "table" and np.any(values != np.asarray(ref.values)):
            self._warn(f"reference beyond the bending limit {self.config.limits.alpha_max:.4f} "
                       f"rad: clamped to +-{bound:.4f} rad")  # fmt: skip
            return dataclasses.replace(ref, values=tuple(float(v) for v in values))
        if ref.kind != "table" and target != ref.target:
            limit = self.config.limits.alpha_max
            self._warn(
                f"target {ref.target:.4f} rad beyond the bending limit {limit:.4f} rad: "
                f"clamped to {target:.4f} rad"
            )
            return dataclasses.replace(ref, target=target)
        return ref

    def _warn(self, text: str) -> None:
        self.warnings.append(text)
        self._event = f"{self._event}; warning: {text}" if self._event else f"warning: {text}"

    def _reset_commander(self) -> None:
        self.commander.reset(self)
        self._frame = None

    def retarget(self, t: float, target: float) -> float:
        """Move to a new bending angle from the reference's value at ``t`` [s] (quintic, the
        reference's move time; from the bending limit less 0.03 rad if beyond it).

        For references that arrive during a run (the ROS bridge's ``~/alpha_ref``). Returns
        the target used [rad]; the log row of the cycle records it as an event.
        """
        now = float(self.reference(t)[0])
        duration = self.reference.duration if self.reference.duration > 0 else 1.0
        pending, self._event = self._event, ""
        ref = Reference(start=now, target=float(target), t0=t, duration=duration)
        self.reference = self._within_limit(ref)  # a warning if clamped
        goal = self.reference.target
        self._event = "; ".join(e for e in (pending, f"retarget {goal:.6f} rad", self._event) if e)
        self.commander.follow(self, self.reference)
        return goal

    def _next_index(self, k: int) -> int:
        """Skip the cycles whose deadline has already passed (an overrun of a full period)."""
        return next_cycle(k, self.clock.now(), self.dt, self.timing)

    def _act(self) -> tuple[TendonParams, StepperConfig, TendonSpringConfig]:
        return self.model.tendons, self.config.stepper, self.config.spring

    def _timed(self, t_sched: float, work: Callable[[Cycle], None], stopping: bool = False) -> None:
        """One cycle at ``t_sched``; in the safe stop (``stopping``) only the world advances
        (if it can) and the work runs: no hook, no camera, no tracker."""
        self.clock.sleep_until(t_sched)
        start = self.clock.now()
        cyc = Cycle(t=start, jitter=start - t_sched)  # the cycle runs at the time it started
        w0 = time.perf_counter()
        retries = self._retries()
        try:
            self._stage = "rig"
            try:
                self.rig.advance(start)
            except Exception:
                if not stopping:
                    raise
            if self.on_cycle is not None and not stopping:
                self._stage = "on_cycle hook"
                self.on_cycle(self, start)
            cyc.event, self._event = self._event, ""
            self._stage = "camera"
            frame = None if stopping else self.rig.frame(start)
            w0 = time.perf_counter()
            if not stopping:
                self._track(cyc, frame)
            work(cyc)
        finally:
            cyc.compute = time.perf_counter() - w0
            retried = self._retries() - retries
            if retried:
                cyc.event = f"{cyc.event}; link retries {retried}" if cyc.event else (
                    f"link retries {retried}")  # fmt: skip
            failure = self._write(cyc)
            self.timing.add(start, cyc.jitter, cyc.compute)
        if failure is not None:
            raise LoopStop(failure)

    def _stop_cycle(self, t_sched: float, target: NDArray[np.float64], event: str) -> None:
        """One cycle of the safe stop's ramp (:meth:`.SafeStop._stop_cycle`)."""

        def work(cyc: Cycle) -> None:
            cyc.flags |= rig_log.FLAG_STOPPING
            cyc.targets, cyc.event = target, event
            self._stopping_logged = True
            try:
                cyc.est = self.estimator.predict(cyc.t)
            except Exception:
                cyc.est = None
            self._send(cyc, target)

        self._timed(t_sched, work, stopping=True)

    def _retries(self) -> int:
        return int(getattr(self.rig.link, "_counts", {}).get("retries", 0))

    # -- one cycle ----------------------------------------------------------------------------

    def _track(self, cyc: Cycle, frame: tuple[float, Image] | None) -> None:
        """Track ``frame`` (in real time: hand it to the worker and take the newest frame it
        has tracked) and use the result."""
        self._stage = "tracker"
        if self._worker is not None:
            if frame is not None:
                self._worker.submit(frame)
            done = self._worker.latest()
            if done is None:
                return
            t_frame, res = done
        elif frame is not None:
            t_frame, res = frame[0], self.tracker.update(frame[1], frame[0])
        else:
            return
        cyc.track, cyc.flags = res, cyc.flags | rig_log.FLAG_FRAME
        self._frames += 1
        if res.valid:
            self.last_track = res
            cyc.meas = inplane_angle(res.alpha, res.gamma, self.config.gamma)
            self._stage = "estimator"
            self.estimator.update(min(t_frame, cyc.t), cyc.meas)
            cyc.flags |= rig_log.FLAG_VALID
            self._valid += 1
            u = res.alpha * np.array([math.cos(res.gamma), math.sin(res.gamma)])
            self._frame = Frame(min(t_frame, cyc.t), u, res.cov)

    def _cycle(self, cyc: Cycle) -> None:
        """The commander's command from the newest valid frame; the supervisor checks it, the
        commander sends it (host) or checks the board's own report (on-board)."""
        est = self._predict(cyc)
        frame, self._frame = self._frame, None
        self.commander.command(self, cyc, frame)
        assert cyc.tensions is not None
        v = 0.0 if cyc.board is not None else cyc.v  # the board reports no virtual acceleration
        self._tensions = cyc.tensions
        self._supervise(cyc, est, v, cyc.tensions)
        self.commander.send(self, cyc)

    def _predict(self, cyc: Cycle) -> AngleEstimate:
        self._stage = "estimator"
        est = self.estimator.predict(cyc.t)
        cyc.est = est
        if math.isfinite(est.alpha):
            self._alpha_ok = est.alpha
        return est

    def _supervise(
        self, cyc: Cycle, est: AngleEstimate, v: float, tensions: NDArray[np.float64]
    ) -> None:
        """The supervisor's checks of the estimate and the cycle's commands."""
        self._stage = "supervisor"
        assert cyc.targets is not None
        age = min(est.age_s, cyc.t)  # before the first frame: the time since the start
        reason = self.supervisor.check(est.alpha, est.alpha_dot, v, tensions, cyc.targets, age)
        if reason is not None:
            raise LoopStop(reason)

    def _host_targets(self) -> None:
        """Before the ramp (:meth:`.SafeStop._host_targets`): the commander's hand-over."""
        self.commander.host_targets(self)

    def _send(self, cyc: Cycle, targets: NDArray[np.float64]) -> None:
        self._stage = "link"
        steps = clip_steps(targets, self.config.stepper)
        cyc.status = self.rig.link.send_targets(steps)
        self._targets = steps.astype(float)
        if not cyc.flags & rig_log.FLAG_STOPPING:
            reason = self.supervisor.check_status(cyc.status)
            if reason is not None:
                raise LoopStop(reason)

    # -- log ----------------------------------------------------------------------------------

    def _note(self, text: str) -> None:
        """A log row with only the time, the stop flag and an event (nothing commanded)."""
        try:
            t = self.clock.now()
        except Exception:
            t = NAN
        self._write(Cycle(t=t, flags=rig_log.FLAG_STOPPING, event=text))

    def _write(self, cyc: Cycle) -> str | None:
        """Log the cycle (:meth:`.SafeStop._log_row`: the reason to stop if that failed for the
        first time); the row is kept in :attr:`last_row` (in the order of
        :func:`~softwrist.io.rig_log.log_columns`) for the ROS bridge."""

        def row() -> list[object]:
            self.last_row: list[object] | None = self._row(cyc)
            return self.last_row

        return self._log_row(row)

    def _reference_at(self, t: float) -> tuple[float, float]:
        """alpha_ref, alpha_dot_ref [rad, rad/s] at ``t`` [s]: the reference's, or the live
        path's in-plane value (along the loop's azimuth)."""
        if self.live is None:
            ref, dref = self.reference(t)
            return float(ref), float(dref)
        u, du, _ = self.live(np.array([t]))
        return float(self.e @ u[0]), float(self.e @ du[0])

    def _row(self, cyc: Cycle) -> list[object]:
        """The log row of a cycle; the model's tendon arrays mapped to the log's sorted order."""
        n_t = self.model.tendons.count
        order = tendon_order(self.model.tendons.labels)
        ref, dref = self._reference_at(cyc.t)
        truth = self.rig.truth()
        x, f_true = truth if truth is not None else (np.full(4, NAN), np.full(n_t, NAN))
        a = math.hypot(x[0], x[1])
        ad = float(self.e @ x[2:]) if a == 0 or math.isnan(a) else float(x[:2] @ x[2:]) / a
        gamma = math.atan2(x[1], x[0]) if a > 0 else (self.config.gamma if a == 0 else NAN)
        tr, est, st, board = cyc.track, cyc.est, cyc.status, cyc.board
        forces = cyc.tensions if cyc.tensions is not None else np.full(n_t, NAN)
        targets = cyc.targets if cyc.targets is not None else np.full(n_t, NAN)
        pos = st.positions if st else (NAN,) * n_t  # the board's report has no positions
        dev_flags = st.flags if st else (board.flags if board else -1)
        return [cyc.t, ref, dref, float(self.e @ x[:2]), ad, gamma, x[0], x[1], cyc.meas,
            est.alpha if est else NAN, cyc.v, *(forces[i] for i in order),
            tr.gamma if tr else NAN, tr.reproj_px if tr else NAN,
            est.alpha_dot if est else NAN, *(f_true[i] for i in order),
            *(targets[i] for i in order), *(pos[i] for i in order), cyc.flags,
            dev_flags, st.rx_errors if st else -1, cyc.jitter * 1e6,
            cyc.compute * 1e6, cyc.solve_s * 1e6, int(cyc.qp_ok), cyc.event]  # fmt: skip
