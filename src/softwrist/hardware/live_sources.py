"""Live command sources driving the rig loop (``softwrist run --live``, ``docs/live.md``).

:class:`LiveDrive` puts a :class:`~softwrist.control.live_command.LiveCommands` path in a
:class:`~.loop.RigLoop`: the host's controller follows it instead of the loop's reference
(``loop.live``: the design previews a target pose's shaped plan, a velocity command's
present pose held) and the log's ``alpha_ref`` is its in-plane value. ``softwrist run
--live`` makes it with :func:`~softwrist.control.live_command.shaped_commands`, so a target
pose from any source goes through the run's shaper. Its sources feed that path:

* the Python API, :meth:`LiveDrive.command` from any thread (stamped with the loop's clock);
* :class:`FileReplay`, a recorded command file (:mod:`softwrist.io.command_file`) replayed in
  time against the loop's clock: each command is pushed in the first cycle at or after its
  time, with its own time;
* :class:`SerialCommands`, an EMG front-end's ``$U`` frames (:mod:`.command_messages`) on a
  serial port, read by a thread with pyserial and stamped with the loop's clock on arrival;
* the ROS 2 bridge's ``~/live_pose`` and ``~/live_velocity`` topics
  (:class:`~.ros_bridge.RosBridge`, which handles them in its own cycle hook).

A source's failure (the port gone, a thread's error) stops the loop safely: :meth:`poll`
raises in the loop's thread, the loop's safe stop follows. The loop's supervisor watches the
in-plane angle along its azimuth; a live path leaves that plane, so the drive also stops the
loop when a tracked frame's whole bending |u| is beyond the supervisor's limit.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import serial
from numpy.typing import ArrayLike

from softwrist.control.live_command import CommandKind, LiveCommand, LiveCommands
from softwrist.errors import DeviceError
from softwrist.hardware import codec
from softwrist.hardware.clock import Clock
from softwrist.hardware.loop_types import LoopStop
from softwrist.simulation.results import SimResult

if TYPE_CHECKING:
    from softwrist.hardware.loop import RigLoop

__all__ = [
    "URAD",
    "CommandSource",
    "FileReplay",
    "LiveDrive",
    "SerialCommands",
    "live_result",
    "user_command",
]

URAD = 1e-6  #: one unit of a ``$U`` frame [rad or rad/s]


class CommandSource(Protocol):
    """A source of live commands for :class:`LiveDrive`."""

    def start(self, path: LiveCommands, clock: Clock) -> None:
        """Begin feeding ``path``, stamping arrivals with ``clock``."""

    def poll(self, t: float) -> None:
        """Every cycle at ``t`` [s], in the loop's thread; raises to stop the run."""

    def close(self) -> None:
        """Stop (idempotent)."""


class LiveDrive:
    """A live path and its sources in a rig loop (module docstring).

    Parameters
    ----------
    path : LiveCommands
        The path the host's controller follows.
    sources : sequence of CommandSource
        What feeds it besides :meth:`command` (none: the Python API only).
    """

    def __init__(self, path: LiveCommands, sources: Sequence[CommandSource] = ()) -> None:
        self.path, self.sources = path, tuple(sources)
        self._clock: Clock | None = None

    def attach(self, loop: RigLoop) -> None:
        """Make ``loop`` follow :attr:`path` and poll the sources every cycle after the hook
        already there (the ROS bridge's). Attach after the bridge."""
        loop.live = self.path
        self._clock = loop.clock
        before = loop.on_cycle
        for source in self.sources:
            source.start(self.path, loop.clock)

        def hook(lp: RigLoop, t: float) -> None:
            if before is not None:
                before(lp, t)
            for source in self.sources:
                source.poll(t)
            self._check_bending(lp)

        loop.on_cycle = hook

    @staticmethod
    def _check_bending(loop: RigLoop) -> None:
        """Stop (:class:`~.loop_types.LoopStop`) when the newest tracked bending |u| is beyond
        the limit: the loop's own check watches its in-plane angle, and a live path leaves the
        plane."""
        track, limit = loop.last_track, loop.config.limits.alpha_max
        if track is not None and abs(track.alpha) > limit:
            raise LoopStop(f"bending limit: |u| = {abs(track.alpha):.4f} rad > {limit:.4f} rad "
                           "(tracked, a live path off the loop's plane)")  # fmt: skip

    def command(self, kind: CommandKind, u: ArrayLike) -> None:
        """A command from Python (any thread): a ``"pose"`` (ux, uy) [rad] or a
        ``"velocity"`` (ux', uy') [rad/s], arriving now on the loop's clock."""
        if self._clock is None:
            raise DeviceError("the live drive is not attached to a loop")
        ux, uy = (float(v) for v in np.asarray(u, dtype=float).reshape(2))
        self.path.push(LiveCommand(self._clock.now(), kind, (ux, uy)))

    def close(self) -> None:
        """Close every source."""
        for source in self.sources:
            source.close()


class FileReplay:
    """Recorded commands replayed in time (module docstring).

    Parameters
    ----------
    commands : sequence of LiveCommand
        In time order (:func:`~softwrist.io.command_file.read_command_file`).
    """

    def __init__(self, commands: Sequence[LiveCommand]) -> None:
        self.commands = tuple(commands)
        self._next = 0
        self._path: LiveCommands | None = None

    def start(self, path: LiveCommands, clock: Clock) -> None:
        """From the first command on."""
        self._path, self._next = path, 0

    def poll(self, t: float) -> None:
        """Push every command due by ``t`` [s] (each with its own time)."""
        assert self._path is not None
        while self._next < len(self.commands) and self.commands[self._next].t <= t + 1e-9:
            self._path.push(self.commands[self._next])
            self._next += 1

    def close(self) -> None:
        """Nothing to close."""


class SerialCommands:
    """An EMG front-end's ``$U`` frames on a serial port (module docstring).

    Parameters
    ----------
    port : str
        The port's device path (``/dev/ttyACM1``, a pseudo-terminal).
    baud : int
        Its baud rate (ignored by USB CDC and pseudo-terminals).

    Attributes
    ----------
    received, lost, rejected : int
        Frames taken, frames missing from the ``seq`` count, frames that failed to decode.
    """

    def __init__(self, port: str, baud: int = 115200) -> None:
        self.port, self.baud = port, baud
        self.received = self.lost = 0
        self.error: str | None = None
        self._decoder = codec.Decoder(codec.FRONT_END_TO_HOST)
        self._serial: Any = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._seq: int | None = None
        self._lock = threading.Lock()

    @property
    def rejected(self) -> int:
        """Frames that failed to decode (checksum, fields, type) and stray bytes."""
        return self._decoder.rejected_frames + self._decoder.garbage_bytes

    def start(self, path: LiveCommands, clock: Clock) -> None:
        """Open the port and read it in a thread."""
        try:
            self._serial = serial.Serial(self.port, self.baud, timeout=0.02)
        except (OSError, serial.SerialException) as exc:
            raise DeviceError(f"cannot open the command port {self.port}: {exc}") from None
        self._thread = threading.Thread(target=self._run, args=(path, clock), daemon=True,
                                        name="softwrist-live-serial")  # fmt: skip
        self._thread.start()

    def _run(self, path: LiveCommands, clock: Clock) -> None:
        try:
            while not self._stop.is_set():
                chunk = self._serial.read(self._serial.in_waiting or 1)  # what is there, now
                for msg in self._decoder.feed(chunk):
                    assert isinstance(msg, codec.UserCommand)
                    self.take(path, clock.now(), msg)
        except Exception as exc:  # the port gone: the loop stops at its next poll
            if not self._stop.is_set():
                self.error = f"{type(exc).__name__}: {exc}"

    def take(self, path: LiveCommands, t: float, msg: codec.UserCommand) -> None:
        """Push the command of ``msg`` arriving at ``t`` [s]; count a gap in ``seq``."""
        kind: CommandKind = "pose" if msg.kind == 0 else "velocity"
        with self._lock:
            if self._seq is not None:
                self.lost += (msg.seq - self._seq - 1) % 65536
            self._seq = msg.seq
            self.received += 1
        path.push(LiveCommand(t, kind, (msg.ux * URAD, msg.uy * URAD)))

    def poll(self, t: float) -> None:
        """Raise :class:`~softwrist.errors.DeviceError` if the reader failed."""
        if self.error is not None:
            raise DeviceError(f"the command port {self.port} failed: {self.error}")

    def close(self) -> None:
        """Stop the reader and close the port."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        if self._serial is not None:
            self._serial.close()


def user_command(seq: int, kind: CommandKind, u: ArrayLike) -> codec.UserCommand:
    """The ``$U`` frame of a command (an EMG front-end's encoder): ``u`` (2,) [rad or rad/s]
    rounded to micro-units."""
    value = np.asarray(u, dtype=float).reshape(2)
    if not all(math.isfinite(float(v)) for v in value):
        raise ValueError(f"a command must be finite, got {value!r}")
    ux, uy = (round(float(v) / URAD) for v in value)
    return codec.UserCommand(seq % 65536, 0 if kind == "pose" else 1, ux, uy)


def live_result(result: SimResult, path: LiveCommands) -> SimResult:
    """``result`` (a rig log read back, :func:`~softwrist.io.rig_log.read_rig_log`) with its
    2-D reference u_ref the live ``path`` at the log's times: what
    :func:`~softwrist.simulation.user.trials.score_trial` scores a live run against (the log
    keeps only its in-plane alpha_ref)."""
    u, _, _ = path(result.t)
    return dataclasses.replace(result, ux_ref=u[:, 0].copy(), uy_ref=u[:, 1].copy())
