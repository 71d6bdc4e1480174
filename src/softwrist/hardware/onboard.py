"""On-board control (protocol version 3): the link's messages and the board as commander.

The board (``firmware/arm``, or the :class:`~.emulator.DeviceEmulator` with the exported library)
runs the controller at 1 kHz and steps the motors itself; the host only tracks the marker. The
host's loop is the one rig loop, :class:`~.loop.RigLoop`, with :class:`OnboardCommander` as its
commander; what is on-board specific is here:

- :class:`OnboardLink` negotiates version 3 and sends its messages;
- :class:`OnboardCommander`, after ENABLE, puts the board in on-board mode (``$M``, the
  controller clock set to the loop's time) and sends the reference as one ``$R`` segment; each
  cycle a valid frame goes to the board as ``$C`` with its exposure time on the board's clock
  (the loop time plus the offset of the board's last status: a board clock that drifts or
  lags, as QEMU's does on a loaded machine, still gets each frame's true age), otherwise ``$G``
  keeps the board's watchdog fed; the board's ``$O`` reply (its controller time, motor
  targets, tensions, flags, overruns, control status) becomes the cycle's commands, which the
  loop's :class:`~.safety.SafetySupervisor` checks as it checks the host's, and then the
  commander checks what only the board reports: its flags, the control bits that end on-board
  control (:data:`~.emulated_controller.CONTROL_STOP_BITS`) and the board leaving on-board mode.

The safe stop is the loop's (:class:`~.safe_stop.SafeStop`): ``$M`` back to host targets (the
ramp starts from the board's last targets), the ramp to pretension at the estimated pose, the
DISABLE; when the link is dead the board's watchdog is relied on, and the outcome says so.

"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from softwrist.control.command import Frame
from softwrist.control.reference import Reference
from softwrist.errors import ConfigError, DeviceError
from softwrist.hardware import codec
from softwrist.hardware.emulated_controller import CONTROL_STOP_BITS
from softwrist.hardware.loop_types import Cycle, LoopStop
from softwrist.hardware.serial_link import SerialLink
from softwrist.io import rig_log

if TYPE_CHECKING:
    from softwrist.hardware.loop import RigLoop

__all__ = ["OnboardCommander", "OnboardLink", "microradians", "microseconds"]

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


class OnboardCommander:
    """The board's controller commands the motors (module docstring).

    Parameters
    ----------
    link : SerialLink
        The rig's link; an :class:`OnboardLink` (protocol version 3).

    Raises
    ------
    ConfigError
        ``link`` is not an :class:`OnboardLink`.
    """

    def __init__(self, link: SerialLink) -> None:
        if not isinstance(link, OnboardLink):
            raise ConfigError("on-board control needs an OnboardLink (protocol version 3)")
        self.link = link
        self.max_overruns = 0  #: the board's overrun count at its last report
        self.board_offset_s = NAN  #: board controller time minus loop time at the last reply [s]

    def reset(self, loop: RigLoop) -> None:
        """Check the reference's kind before the motors are enabled."""
        if loop.reference.kind not in ("quintic", "min-jerk", "step"):
            raise ConfigError(
                f"on-board control takes quintic or step references, not {loop.reference.kind}"
            )
        self.board_offset_s = NAN

    def start(self, loop: RigLoop) -> str:
        """``$M`` (on-board, the controller clock at the loop's time), then the ``$R``."""
        loop._stage = "link"
        status = self.link.set_mode(codec.Mode.ONBOARD, loop.clock.now())
        if not status.flags & codec.StatusFlag.ONBOARD:
            raise DeviceError(f"device on {self.link.port} did not enter on-board mode")
        self.link.send_segment(loop.reference, loop.config.gamma)
        return "on-board control started"

    def command(self, loop: RigLoop, cyc: Cycle, frame: Frame | None) -> None:
        """The frame (or ``$G``) to the board; its report becomes the cycle's commands."""
        loop._stage = "link"
        st = self._send_frame(frame) if frame is not None else None
        if st is None:
            st = self.link.get_status()
        n_t = loop.model.tendons.count
        self.board_offset_s = _wrapped(st.t_us * 1e-6 - cyc.t)
        self.max_overruns = st.overruns
        cyc.board, cyc.v, cyc.qp_ok = st, NAN, not st.control & 2
        cyc.targets = np.array(st.targets[:n_t], dtype=float)
        cyc.tensions = np.array(st.tensions_mn[:n_t], dtype=float) * 1e-3
        loop._targets = cyc.targets
        if st.control & 1:
            cyc.flags |= rig_log.FLAG_OUTER

    def _send_frame(self, frame: Frame) -> codec.OnboardStatus:
        offset = self.board_offset_s if math.isfinite(self.board_offset_s) else 0.0
        try:  # its age on the board's clock
            return self.link.send_frame(frame.t_exposure + offset, frame.u)
        except DeviceError:
            # a board that left on-board mode (its emergency stop, a fault) refuses the frame:
            # its status says why, and the checks report that, not the refusal
            status = self.link.get_status()
            if (
                status.flags & codec.StatusFlag.ONBOARD
                and not status.flags & codec.StatusFlag.ESTOP
            ):
                raise
            return status

    def send(self, loop: RigLoop, cyc: Cycle) -> None:
        """The board's flags, the control bits that end on-board control, its mode."""
        loop._stage = "supervisor"
        st = cyc.board
        assert st is not None
        reason = loop.supervisor.check_status(_as_status(st))
        if reason is None and st.control & CONTROL_STOP_BITS:
            reason = f"on-board controller reported status bits {st.control & CONTROL_STOP_BITS}"
        if reason is None and not st.flags & codec.StatusFlag.ONBOARD:
            reason = "device left on-board mode"
        if reason is not None:
            raise LoopStop(reason)

    def follow(self, loop: RigLoop, reference: Reference) -> None:
        """The new reference to the board as one ``$R`` segment."""
        loop._stage = "link"
        self.link.send_segment(reference, loop.config.gamma)

    def host_targets(self, loop: RigLoop) -> None:
        """``$M`` back to host targets; the ramp starts from the board's last targets."""
        loop._stage = "link"
        st = self.link.set_mode(codec.Mode.HOST_TARGETS, loop.clock.now())
        loop._targets = np.array(st.targets[: loop.model.tendons.count], dtype=float)


def _wrapped(offset: float) -> float:
    """A clock offset [s] from 32-bit microsecond stamps, in [-2147.48, 2147.48) s."""
    half = 2**31 * 1e-6
    return (offset + half) % (2 * half) - half


def _as_status(st: codec.OnboardStatus) -> codec.StatusReply:
    """The flags of an on-board status as a STATUS, for :meth:`SafetySupervisor.check_status`."""
    return codec.StatusReply(st.seq, (0, 0, 0, 0), st.flags, 0)
