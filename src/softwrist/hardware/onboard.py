"""The host's loop when the controller runs on the board (protocol version 3).

The board (``firmware/arm``, or the :class:`~.emulator.DeviceEmulator` with the exported library)
runs the controller at 1 kHz and steps the motors itself; the host only tracks the marker. Each
cycle of :class:`OnboardLoop` at ``t_k = k / rate_hz``:

1. the rig advances to t_k (the virtual plant integrates; hardware does nothing);
2. a camera frame that arrived is tracked; a valid one corrects the in-plane estimator (for the
   safety limits) and goes to the board as ``$C`` with its exposure time on the board's clock
   (the loop time plus the offset of the board's last status: a board clock that drifts or
   lags, as QEMU's does on a loaded machine, still gets each frame's true age); otherwise
   ``$G`` keeps the board's watchdog fed;
3. the board's ``$O`` reply (its controller time, motor targets, tensions, flags, overruns,
   control status) is checked by the :class:`~.safety.SafetySupervisor`, as the host-side
   loop checks its own commands, plus the control bits that end on-board control
   (:data:`~.emulated_controller.CONTROL_STOP_BITS`) and the board leaving on-board mode;
4. the cycle is logged in the rig log's columns (:func:`~softwrist.io.rig_log.log_columns`).

Start: ENABLE, ``$M`` (on-board, the controller clock set to the loop's time) and the reference
as one ``$R`` segment. Anything that ends the run (a stop reason, a DeviceError, an exception,
Ctrl-C, a :class:`~.safety.StopSignal`, the end) leads to the host-side loop's safe stop
(:class:`~.safe_stop.SafeStop`): ``$M`` back to host targets, the ramp from the board's last
targets to the pretension targets at the estimated pose, then DISABLE; when the link is dead
the board's watchdog is relied on, and the outcome says so.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from softwrist.control.angle_estimator import AngleEstimator, inplane_angle
from softwrist.control.reference import Reference
from softwrist.errors import ConfigError, DeviceError
from softwrist.hardware import codec
from softwrist.hardware.clock import Clock
from softwrist.hardware.emulated_controller import CONTROL_STOP_BITS
from softwrist.hardware.loop import POSE_MARGIN
from softwrist.hardware.loop_types import (  # the host-side loop's contracts and stop reasons
    FrameTracker,
    LoopConfig,
    LoopStop,
    Rig,
    RunOutcome,
    next_cycle,
    stop_cause,
)
from softwrist.hardware.safe_stop import SafeStop
from softwrist.hardware.safety import SafetySupervisor, StopSignal, pretension_steps
from softwrist.hardware.serial_link import SerialLink
from softwrist.io import rig_log
from softwrist.io.logs import tendon_order
from softwrist.io.rig_log import RigLogWriter, log_columns
from softwrist.io.run_stats import RunMetrics, TimingStats
from softwrist.model.actuation import StepperConfig, TendonSpringConfig, clip_steps
from softwrist.model.params import TendonParams, WristParams

__all__ = ["OnboardLink", "OnboardLoop", "microradians", "microseconds"]

FloatArray = NDArray[np.float64]
NAN = float("nan")


def microseconds(t: float) -> int:
    """``t`` [s] as the protocol's microseconds modulo 2^32."""
    return round(t * 1e6) % 2**32


def microradians(u: FloatArray | tuple[float, float]) -> tuple[int, int]:
    """A curvature (ux, uy) [rad] in the protocol's microradians (within +-4 rad)."""
    a, b = (min(max(round(float(x) * 1e6), -4_000_000), 4_000_000) for x in u)
    return (a, b)


class _Make:
    """A request ``seq -> message`` that names its type for the link's errors."""

    def __init__(self, cls: type[codec.Message], *args: Any) -> None:
        self.TAG, self._cls, self._args = cls.TAG, cls, args

    def __call__(self, seq: int) -> codec.Message:
        return self._cls(seq, *self._args)


class OnboardLink(SerialLink):
    """A :class:`SerialLink` that negotiates protocol version 3 and sends its messages.

    The HELLO asks for version 3; a board that does not answer it (a version 2 firmware drops
    the frame) is asked the version 2 way, then once more for version 3 (a board slow to start
    answers now), so the error names the version a version 2 board speaks.
    """

    def handshake(self) -> codec.HelloReply:
        """HELLO for version 3; DeviceError if the board speaks another."""
        want = codec.ONBOARD_VERSION
        try:
            reply = self._request(_Make(codec.Hello, want), codec.HelloReply)
        except DeviceError:
            if not self.is_open:
                raise
            reply = self._request(codec.Hello, codec.HelloReply)  # alive: slow, or version 2?
            try:
                reply = self._request(_Make(codec.Hello, want), codec.HelloReply)
            except DeviceError:
                if not self.is_open:
                    raise
        if reply.version != want:
            raise DeviceError(
                f"device on {self.port} speaks protocol version {reply.version}, expected {want} "
                f"for on-board control (firmware {reply.firmware_id})"
            )
        self.hello = reply
        return reply

    def set_mode(self, mode: codec.Mode, t: float) -> codec.OnboardStatus:
        """Switch the board's mode; on-board mode starts the controller clock at ``t`` [s]."""
        return self._request(_Make(codec.SetMode, int(mode), microseconds(t)), codec.OnboardStatus)

    def send_frame(self, t_exposure: float, u: FloatArray) -> codec.OnboardStatus:
        """A tracked frame: exposure time [s] on the loop clock, curvature (ux, uy) [rad]."""
        msg = _Make(codec.CameraFrame, microseconds(t_exposure), microradians(u))
        return self._request(msg, codec.OnboardStatus)

    def send_segment(self, ref: Reference, gamma: float) -> codec.OnboardStatus:
        """The reference ``ref`` (quintic or step) in the bending plane ``gamma`` [rad]."""
        if ref.kind not in ("quintic", "min-jerk", "step"):
            raise ConfigError(f"on-board control takes quintic or step references, not {ref.kind}")
        e = np.array([math.cos(gamma), math.sin(gamma)])
        duration = 0 if ref.kind == "step" else round(ref.duration * 1e6)
        msg = _Make(codec.PathSegment, microseconds(ref.t0), duration,
                    microradians(ref.start * e), microradians(ref.target * e))  # fmt: skip
        return self._request(msg, codec.OnboardStatus)

    def get_status(self) -> codec.OnboardStatus:
        """Keep the watchdog fed and read the on-board status."""
        return self._request(codec.GetStatus, codec.OnboardStatus)


@dataclass
class _Row:
    """Numbers of one cycle, for the log."""

    t: float
    jitter: float = 0.0
    compute: float = 0.0
    meas: float = NAN
    gamma_meas: float = NAN
    reproj: float = NAN
    status: codec.OnboardStatus | None = None
    targets: FloatArray | None = None
    flags: int = 0
    event: str = ""


class OnboardLoop(SafeStop):
    """The host's loop of on-board control (module docstring).

    Parameters
    ----------
    rig : Rig
        Link (an :class:`OnboardLink`), camera and world.
    tracker : FrameTracker
        Frame to (alpha, gamma).
    model : WristParams
        The wrist model (tendon layout, for the safe stop and the log).
    reference : Reference
        alpha_ref(t) [rad], quintic or step; clamped to the bending limit less
        :data:`~.loop.POSE_MARGIN`.
    config : LoopConfig
        Host rate, duration, bending plane, limits, actuators.
    clock : Clock
        The loop's clock (real time: the board keeps its own).
    log : RigLogWriter, optional
        Per-cycle log.
    """

    def __init__(
        self,
        rig: Rig,
        tracker: FrameTracker,
        model: WristParams,
        reference: Reference,
        config: LoopConfig,
        clock: Clock,
        log: RigLogWriter | None = None,
    ) -> None:
        if not isinstance(rig.link, OnboardLink):
            raise ConfigError("on-board control needs an OnboardLink (protocol version 3)")
        self.rig, self.link, self.tracker, self.model = rig, rig.link, tracker, model
        self.config, self.clock, self.log = config, clock, log
        self.dt = 1.0 / config.rate_hz
        bound = max(config.limits.alpha_max - POSE_MARGIN, 0.0)
        self.warnings: list[str] = []
        if abs(reference.target) > bound:
            limit = config.limits.alpha_max
            self.warnings.append(
                f"target {reference.target:.4f} rad beyond the bending limit {limit:.4f} rad: "
                f"clamped to {bound:.4f} rad"
            )
            reference = Reference(kind=reference.kind, start=reference.start,
                                  target=math.copysign(bound, reference.target),
                                  t0=reference.t0, duration=reference.duration)  # fmt: skip
        self.reference = reference
        self.e = np.array([math.cos(config.gamma), math.sin(config.gamma)])
        self.estimator = AngleEstimator(config.estimator)
        self.supervisor = SafetySupervisor(config.limits, config.stepper)
        self.progress: Callable[[float], None] | None = None
        self._stage = "loop"
        self.max_overruns = 0  #: the board's overrun count at the end of on-board control
        self.board_offset_s = NAN  #: board controller time minus loop time at the last reply [s]

    def run(self) -> RunOutcome:
        """Enable, start on-board control, run to the end or a stop, then the safe stop."""
        self.clock.reset()
        self.timing = TimingStats(self.dt)
        labels = self.model.tendons.labels
        self.metrics = RunMetrics(log_columns(labels), labels, self.reference.t0)
        self._frames = self._valid = 0
        self._targets = pretension_steps(0.0, np.zeros(2), *self._act())
        self._alpha_ok, self._first_event, self._log_failed = 0.0, "", False
        k, reason, signum = 0, "completed", None
        try:
            self.estimator.reset(0.0)
            self._start()
            n = round(self.config.duration_s * self.config.rate_hz)
            every = max(round(0.5 * self.config.rate_hz), 1)
            while k < n:
                self._timed(k * self.dt)
                if self.progress is not None and k % every == 0:
                    self.progress(k * self.dt)
                k = self._next_index(k + 1)
        except (Exception, KeyboardInterrupt, StopSignal) as exc:
            reason, signum = stop_cause(self._stage, exc)
        stop_t, stop_mono = self.clock.now(), time.monotonic()
        ramped, disabled, problem = self._safe_stop(k * self.dt, reason)
        return RunOutcome(reason, self.timing.cycles, stop_t, stop_mono, disabled, self._frames,
                          self._valid, self.timing, self.link.counters, ramped, problem,
                          self.log.error if self.log is not None else None, tuple(self.warnings),
                          signum, self.metrics.metrics() if self.metrics.n else None)  # fmt: skip

    def _next_index(self, k: int) -> int:
        """Skip the cycles whose deadline has already passed (an overrun of a full period)."""
        return next_cycle(k, self.clock.now(), self.dt, self.timing)

    def _act(self) -> tuple[TendonParams, StepperConfig, TendonSpringConfig]:
        return self.model.tendons, self.config.stepper, self.config.spring

    def _start(self) -> None:
        self._stage = "link"
        self.link.enable()
        status = self.link.set_mode(codec.Mode.ONBOARD, self.clock.now())
        if not status.flags & codec.StatusFlag.ONBOARD:
            raise DeviceError(f"device on {self.link.port} did not enter on-board mode")
        self.link.send_segment(self.reference, self.config.gamma)
        self._first_event = "on-board control started"
        if self.warnings:
            self._first_event += "; warning: " + "; ".join(self.warnings)

    def _timed(self, t_sched: float) -> None:
        self.clock.sleep_until(t_sched)
        start = self.clock.now()
        row = _Row(t=t_sched, jitter=start - t_sched, event=self._first_event)
        self._first_event = ""
        w0 = time.perf_counter()
        try:
            self._stage = "rig"
            self.rig.advance(start)
            self._stage = "camera"
            frame = self.rig.frame(start)
            w0 = time.perf_counter()
            row.status = self._frame(row, frame) if frame is not None else None
            self._stage = "link"
            if row.status is None:
                row.status = self.link.get_status()
            self._check(row)
        finally:
            row.compute = time.perf_counter() - w0
            failure = self._write(row)
            self.timing.add(start, row.jitter, row.compute)
        if failure is not None:  # a full disk, a log write error: the safe stop, with the cause
            raise LoopStop(failure)

    def _frame(self, row: _Row, frame: tuple[float, Any]) -> codec.OnboardStatus | None:
        """Track a frame; a valid one goes to the board (its reply returned)."""
        t_frame, image = frame
        self._stage = "tracker"
        res = self.tracker.update(image, t_frame)
        row.flags |= rig_log.FLAG_FRAME
        self._frames += 1
        if not res.valid:
            return None
        t_exp = min(t_frame, row.t)
        row.meas = inplane_angle(res.alpha, res.gamma, self.config.gamma)
        row.gamma_meas, row.reproj = res.gamma, res.reproj_px
        self._stage = "estimator"
        self.estimator.update(t_exp, row.meas)
        row.flags |= rig_log.FLAG_VALID
        self._valid += 1
        u = res.alpha * np.array([math.cos(res.gamma), math.sin(res.gamma)])
        self._stage = "link"
        offset = self.board_offset_s if math.isfinite(self.board_offset_s) else 0.0
        try:
            return self.link.send_frame(t_exp + offset, u)  # its age on the board's clock
        except DeviceError:
            # a board that left on-board mode (its emergency stop, a fault) refuses the frame:
            # its status says why, and the supervisor's check reports that, not the refusal
            status = self.link.get_status()
            if (
                status.flags & codec.StatusFlag.ONBOARD
                and not status.flags & codec.StatusFlag.ESTOP
            ):
                raise
            return status

    def _check(self, row: _Row) -> None:
        """The supervisor's checks of the estimate and of the board's commands."""
        self._stage = "supervisor"
        st = row.status
        assert st is not None
        self.board_offset_s = _wrapped(st.t_us * 1e-6 - row.t)
        self.max_overruns = st.overruns
        row.targets = np.array(st.targets[: self.model.tendons.count], dtype=float)
        self._targets = row.targets
        tensions = np.array(st.tensions_mn[: self.model.tendons.count], dtype=float) * 1e-3
        est = self.estimator.predict(row.t)
        if math.isfinite(est.alpha):
            self._alpha_ok = est.alpha
        if st.control & 1:
            row.flags |= rig_log.FLAG_OUTER
        age = min(est.age_s, row.t)
        reason = self.supervisor.check(est.alpha, est.alpha_dot, 0.0, tensions, row.targets, age)
        reason = reason or self.supervisor.check_status(_as_status(st))
        if reason is None and st.control & CONTROL_STOP_BITS:
            reason = f"on-board controller reported status bits {st.control & CONTROL_STOP_BITS}"
        if reason is None and not st.flags & codec.StatusFlag.ONBOARD:
            reason = "device left on-board mode"
        if reason is not None:
            raise LoopStop(reason)

    def _host_targets(self) -> None:
        """``$M`` back to host targets; the ramp starts from the board's last targets."""
        self._stage = "link"
        st = self.link.set_mode(codec.Mode.HOST_TARGETS, self.clock.now())
        self._targets = np.array(st.targets[: self.model.tendons.count], dtype=float)

    def _stop_cycle(self, t_sched: float, target: FloatArray, event: str) -> None:
        """One cycle of the safe stop's ramp (:meth:`.SafeStop._stop_cycle`); not counted in
        :attr:`timing` (the board's control, not the host's, is what the run measures)."""
        self.clock.sleep_until(t_sched)
        start = self.clock.now()
        row = _Row(t=t_sched, jitter=start - t_sched, targets=target,
                   flags=rig_log.FLAG_STOPPING, event=event)  # fmt: skip
        w0 = time.perf_counter()
        try:
            self._stage = "rig"
            try:
                self.rig.advance(start)
            except Exception:
                pass  # the world may be gone; the motors still get the ramp
            self._stage = "link"
            steps = clip_steps(target, self.config.stepper)
            self.link.send_targets(steps)
            self._targets = steps.astype(float)
        finally:
            row.compute = time.perf_counter() - w0
            self._stopping_logged = True
            self._write(row)

    def _note(self, text: str) -> None:
        self._write(_Row(t=self.clock.now(), flags=rig_log.FLAG_STOPPING, event=text))

    def _write(self, row: _Row) -> str | None:
        """Log the row (:meth:`.SafeStop._log_row`: the reason to stop if that failed for the
        first time)."""
        return self._log_row(lambda: self._values(row))

    def _values(self, row: _Row) -> list[object]:
        """The rig log's row (the host-side loop's columns; what the board does not report,
        the virtual acceleration, the positions and the solve time, is NaN)."""
        n_t = self.model.tendons.count
        order = tendon_order(self.model.tendons.labels)
        ref, dref = (float(x) for x in self.reference(row.t))
        truth = self.rig.truth()
        x, f_true = truth if truth is not None else (np.full(4, NAN), np.full(n_t, NAN))
        a = math.hypot(x[0], x[1])
        ad = float(self.e @ x[2:]) if a == 0 or math.isnan(a) else float(x[:2] @ x[2:]) / a
        gamma = math.atan2(x[1], x[0]) if a > 0 else (self.config.gamma if a == 0 else NAN)
        st = row.status
        forces = np.array(st.tensions_mn[:n_t]) * 1e-3 if st else np.full(n_t, NAN)
        targets = row.targets if row.targets is not None else np.full(n_t, NAN)
        est = self.estimator.predict(row.t) if st else None
        return [row.t, ref, dref, float(self.e @ x[:2]), ad, gamma, x[0], x[1], row.meas,
                est.alpha if est else NAN, NAN, *(forces[i] for i in order), row.gamma_meas,
                row.reproj, est.alpha_dot if est else NAN, *(f_true[i] for i in order),
                *(targets[i] for i in order), *(NAN for _ in order), row.flags,
                st.flags if st else -1, -1, row.jitter * 1e6, row.compute * 1e6, NAN,
                int(not (st.control & 2)) if st else 1, row.event]  # fmt: skip


def _wrapped(offset: float) -> float:
    """A clock offset [s] from 32-bit microsecond stamps, in [-2147.48, 2147.48) s."""
    half = 2**31 * 1e-6
    return (offset + half) % (2 * half) - half


def _as_status(st: codec.OnboardStatus) -> codec.StatusReply:
    """The flags of an on-board status as a STATUS, for :meth:`SafetySupervisor.check_status`."""
    return codec.StatusReply(st.seq, (0, 0, 0, 0), st.flags, 0)
