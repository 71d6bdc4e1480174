"""Host side of the wrist protocol over a serial port (pyserial).

:class:`SerialLink` opens the port, resets the board (tolerating ``ENOTTY`` on pseudo-terminals),
waits for the boot banner within a deadline, checks the protocol version with HELLO, then sends
requests and matches replies by sequence number. A lost reply (no reply within
``reply_timeout_s``, or a reply frame the decoder rejected while it was awaited) is retried at
once, up to ``retries`` times and within ``retry_budget_s`` for the whole request, a budget kept
below the device's watchdog (500 ms on the firmware) so that a request the link gives up on still
leaves the board to disable itself. Every failure is a :class:`~softwrist.errors.DeviceError`
with a one-line message; after an I/O failure (unplug, stalled writes) the link is closed.
"""

from __future__ import annotations

import errno
import math
import os
import select
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from types import TracebackType
from typing import Any, TypeVar

import numpy as np
import serial
from numpy.typing import ArrayLike

from softwrist.errors import ConfigError, DeviceError
from softwrist.hardware import codec

__all__ = ["LinkConfig", "LinkCounters", "SerialLink"]

_T = TypeVar("_T")
_I32 = (-(2**31), 2**31 - 1)
_NAMES = {"H": "HELLO", "T": "TARGET", "E": "ENABLE", "D": "DISABLE", "X": "ESTOP", "P": "PING",
          "C": "FRAME", "R": "SEGMENT", "M": "MODE", "G": "STATUS"}  # fmt: skip


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:300] or type(exc).__name__


@dataclass(frozen=True)
class LinkConfig:
    """Settings of a :class:`SerialLink` (times in s).

    Parameters
    ----------
    baudrate : int
        Line rate in bit/s (ignored by pseudo-terminals and native USB), > 0.
    reply_timeout_s : float
        Wait for the reply to one attempt of a request, > 0.
    retry_budget_s : float or None
        No attempt is started after this long since the request's first one, > 0 (keep the
        whole request below the device watchdog: the firmware disables the motors after 500 ms
        without a valid frame); None: ``(retries + 1) * reply_timeout_s``.
    write_timeout_s : float
        A write blocked this long (stalled device) is an error, > 0.
    boot_timeout_s : float
        Deadline for the boot banner after the port is opened, > 0.
    retries : int
        Extra attempts of a request after a lost reply, >= 0 (bounded by ``retry_budget_s``).
    reset_on_open : bool
        Pulse DTR to reset the board after opening (a pty's ``ENOTTY`` is ignored).
    wait_for_banner : bool
        Wait for the boot banner before the handshake (False for boards that do not reset).
    expected_version : int
        Protocol version the device must announce.
    poll_s : float
        Granularity of reads in s, > 0 (data wakes a read at once; this bounds idle waits).
    """

    baudrate: int = 115200
    reply_timeout_s: float = 0.1
    retry_budget_s: float | None = None
    write_timeout_s: float = 0.5
    boot_timeout_s: float = 3.0
    retries: int = 2
    reset_on_open: bool = True
    wait_for_banner: bool = True
    expected_version: int = codec.PROTOCOL_VERSION
    poll_s: float = 0.005

    def __post_init__(self) -> None:
        for name in ("reply_timeout_s", "write_timeout_s", "boot_timeout_s", "poll_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"{name} must be a finite number > 0 s, got {value!r}")
        budget = self.retry_budget_s
        if budget is not None and not (math.isfinite(budget) and budget > 0):
            raise ConfigError(f"retry_budget_s must be a finite number > 0 s, got {budget!r}")
        if self.baudrate <= 0:
            raise ConfigError(f"baudrate must be > 0 bit/s, got {self.baudrate!r}")
        if self.retries < 0:
            raise ConfigError(f"retries must be >= 0, got {self.retries!r}")


@dataclass(frozen=True)
class LinkCounters:
    """Traffic and error counts of a link since it was created.

    Attributes
    ----------
    requests, replies, retries, timeouts : int
        Request frames written (every attempt), replies matched, attempts repeated after a lost
        reply, attempts that got no reply in time (including those cut short by a rejected
        frame).
    failed_requests : int
        Requests given up after their last attempt or their retry budget.
    stale_replies : int
        Valid replies whose sequence number matched no waiting request (late or duplicated).
    rejected_frames, garbage_bytes : int
        Received frames rejected by the decoder (checksum, format, length, truncation) and
        received bytes outside any frame.
    """

    requests: int
    replies: int
    retries: int
    timeouts: int
    failed_requests: int
    stale_replies: int
    rejected_frames: int
    garbage_bytes: int


class SerialLink:
    """A connection to the wrist's board, real or a :class:`~.emulator.DeviceEmulator`.

    Parameters
    ----------
    port : str
        Serial device path (``/dev/ttyACM0``, or an emulator's ``/dev/pts/N``).
    config : LinkConfig, optional
        Timeouts, retries and reset behaviour.
    serial_factory : callable, optional
        Called as ``serial_factory(port=..., baudrate=..., timeout=..., write_timeout=...,
        exclusive=True)`` to open the port; :class:`serial.Serial` by default.
    """

    def __init__(
        self,
        port: str,
        config: LinkConfig | None = None,
        serial_factory: Callable[..., Any] = serial.Serial,
    ) -> None:
        self.port = port
        self.config = config if config is not None else LinkConfig()
        self._factory = serial_factory
        self._ser: Any = None
        self._decoder = codec.Decoder()
        self._inbox: deque[codec.Message] = deque()
        self._seq = 0
        names = ("requests", "replies", "retries", "timeouts", "failed_requests", "stale_replies")
        self._counts = dict.fromkeys(names, 0)
        self.hello: codec.HelloReply | None = None  # the handshake reply
        self.last_rtt_s = math.nan  # round-trip time of the last matched reply, s

    # -- lifecycle ----------------------------------------------------------------------------

    @property
    def is_open(self) -> bool:
        """True between a successful :meth:`open` and :meth:`close` or an I/O failure."""
        return self._ser is not None

    def open(self) -> codec.HelloReply:
        """Open the port, reset the board, wait for its banner and do the handshake.

        Returns
        -------
        codec.HelloReply
            The device's protocol version and firmware id (also in :attr:`hello`).

        Raises
        ------
        DeviceError
            Port not openable, no banner in time, no HELLO reply, or the wrong version.
        """
        if self._ser is not None:
            raise DeviceError(f"serial link to {self.port} is already open")
        cfg = self.config
        try:
            self._ser = self._factory(
                port=self.port,
                baudrate=cfg.baudrate,
                timeout=cfg.poll_s,
                write_timeout=cfg.write_timeout_s,
                exclusive=True,
            )
        except (serial.SerialException, OSError, ValueError) as exc:
            raise DeviceError(f"cannot open serial port {self.port}: {_one_line(exc)}") from None
        try:
            if cfg.reset_on_open:
                self._io(self._pulse_dtr, "reset")
            if cfg.wait_for_banner:
                self._await_banner(time.monotonic() + cfg.boot_timeout_s)
            return self.handshake()
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        """Close the port (idempotent); the board keeps running until its watchdog trips."""
        ser, self._ser = self._ser, None
        if ser is not None:
            try:
                ser.close()
            except (serial.SerialException, OSError):
                pass

    def __enter__(self) -> SerialLink:
        self.open() if not self.is_open else None
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    # -- requests -----------------------------------------------------------------------------

    def handshake(self) -> codec.HelloReply:
        """Send HELLO and check the protocol version; returns the reply."""
        reply = self._request(codec.Hello, codec.HelloReply)
        if reply.version != self.config.expected_version:
            raise DeviceError(
                f"device on {self.port} speaks protocol version {reply.version}, "
                f"expected {self.config.expected_version} (firmware {reply.firmware_id})"
            )
        self.hello = reply
        return reply

    def send_targets(self, steps: ArrayLike) -> codec.StatusReply:
        """Send absolute targets for the four motors and return the device's status.

        Parameters
        ----------
        steps : array_like, shape (4,)
            Targets in microsteps (rounded to integers), int32 range. The device ignores
            targets while it is disabled (see ``codec.StatusReply.enabled``).

        Returns
        -------
        codec.StatusReply
            Positions (microsteps) and flags when the targets were received.
        """
        positions = _target_positions(steps)
        return self._request(lambda seq: codec.Target(seq, positions), codec.StatusReply)

    def enable(self) -> codec.StatusReply:
        """Energise the drivers (clears the WATCHDOG and ESTOP flags); returns the status."""
        return self._request(codec.Enable, codec.StatusReply)

    def disable(self) -> codec.StatusReply:
        """De-energise the drivers at once; returns the status."""
        return self._request(codec.Disable, codec.StatusReply)

    def estop(self) -> codec.StatusReply:
        """Emergency stop: disable at once and latch ESTOP until :meth:`enable`."""
        return self._request(codec.EStop, codec.StatusReply)

    def ping(self) -> codec.StatusReply:
        """Keep the watchdog fed and read the status."""
        return self._request(codec.Ping, codec.StatusReply)

    def stream_targets(self, steps: ArrayLike) -> int:
        """Write targets without waiting for the reply (streaming); returns the sequence number.

        Collect the replies with :meth:`poll_replies`. A stalled device makes this raise a
        DeviceError after ``write_timeout_s`` once the port's buffers are full.
        """
        positions = _target_positions(steps)
        seq = self._next_seq()
        self._write(codec.encode(codec.Target(seq, positions)))
        return seq

    def poll_replies(self) -> list[codec.StatusReply]:
        """Read what has arrived without blocking and return the status replies in order."""
        ser = self._require_open()
        waiting = self._io(lambda: ser.in_waiting, "read")
        if waiting:
            self._inbox.extend(self._decoder.feed(self._io(lambda: ser.read(waiting), "read")))
        out: list[codec.StatusReply] = []
        while self._inbox:
            msg = self._inbox.popleft()
            self._check_not_banner(msg)
            if isinstance(msg, codec.StatusReply):
                out.append(msg)
        return out

    @property
    def counters(self) -> LinkCounters:
        """A snapshot of the traffic and error counts."""
        d = self._decoder
        return LinkCounters(
            **self._counts, rejected_frames=d.rejected_frames, garbage_bytes=d.garbage_bytes
        )

    # -- internals ----------------------------------------------------------------------------

    def _request(self, make: Callable[[int], codec.Message], expect: type[_T]) -> _T:
        name = _NAMES[getattr(make, "TAG", "T")]
        cfg = self.config
        budget = cfg.retry_budget_s
        if budget is None:
            budget = (cfg.retries + 1) * cfg.reply_timeout_s
        budget_end = time.monotonic() + budget
        attempts = 0
        while attempts <= cfg.retries and (attempts == 0 or time.monotonic() < budget_end):
            if attempts:
                self._counts["retries"] += 1
            attempts += 1
            seq = self._next_seq()
            started = time.perf_counter()
            self._write(codec.encode(make(seq)))
            deadline = time.monotonic() + cfg.reply_timeout_s
            reply = self._await_reply(seq, deadline)
            if reply is None:
                self._counts["timeouts"] += 1
                continue
            self.last_rtt_s = time.perf_counter() - started
            self._counts["replies"] += 1
            if isinstance(reply, codec.Nack):
                reason = _nack_reason(reply.code)
                raise DeviceError(f"device on {self.port} refused {name}: {reason}")
            if not isinstance(reply, expect):
                raise DeviceError(f"device on {self.port} answered {name} with {reply!r}")
            return reply
        self._counts["failed_requests"] += 1
        raise DeviceError(
            f"no reply from {self.port} to {name} after {attempts} attempt(s) "
            f"of {cfg.reply_timeout_s} s within {budget:g} s"
        )

    def _await_reply(self, seq: int, deadline: float) -> codec.Message | None:
        # None at the deadline, or at once when a frame is rejected (most likely the reply).
        rejected = self._decoder.rejected_frames
        while True:
            while self._inbox:
                msg = self._inbox.popleft()
                self._check_not_banner(msg)
                if getattr(msg, "seq", None) == seq:
                    return msg
                self._counts["stale_replies"] += 1
            if time.monotonic() >= deadline or self._decoder.rejected_frames != rejected:
                return None
            self._read_some()

    def _await_banner(self, deadline: float) -> None:
        while time.monotonic() < deadline:
            while self._inbox:
                if isinstance(self._inbox.popleft(), codec.Banner):
                    return
            self._read_some()
        raise DeviceError(
            f"no boot banner from {self.port} within {self.config.boot_timeout_s} s "
            "(not a softwrist board, or it did not reset)"
        )

    def _read_some(self) -> None:  # wait up to poll_s for a byte, then take all that arrived
        ser = self._require_open()
        data = self._io(lambda: ser.read(1), "read")
        if data:
            waiting = self._io(lambda: ser.in_waiting, "read")
            if waiting:
                data += self._io(lambda: ser.read(waiting), "read")
            self._inbox.extend(self._decoder.feed(data))

    def _check_not_banner(self, msg: codec.Message) -> None:
        if isinstance(msg, codec.Banner):
            self.close()
            raise DeviceError(f"device on {self.port} rebooted unexpectedly (banner received)")

    def _write(self, frame: bytes) -> None:
        ser = self._require_open()
        self._io(lambda: _write_all(ser, frame, self.config.write_timeout_s), "write")
        self._counts["requests"] += 1

    def _pulse_dtr(self) -> None:  # an Uno resets on the edge; a pty answers ENOTTY
        try:
            self._ser.dtr = False
            self._ser.dtr = True
        except OSError as exc:
            if exc.errno not in (errno.ENOTTY, errno.EINVAL):
                raise

    def _io(self, op: Callable[[], _T], what: str) -> _T:
        # Run a pyserial call; an I/O failure closes the link and becomes a DeviceError.
        try:
            return op()
        except serial.SerialTimeoutException:
            self.close()
            raise DeviceError(
                f"{what} to {self.port} timed out after {self.config.write_timeout_s} s "
                "(device stalled, not reading)"
            ) from None
        except (serial.SerialException, OSError) as exc:
            self.close()
            raise DeviceError(f"serial {what} on {self.port} failed: {_one_line(exc)}") from None

    def _require_open(self) -> Any:
        if self._ser is None:
            raise DeviceError(f"serial link to {self.port} is closed")
        return self._ser

    def _next_seq(self) -> int:
        self._seq = (self._seq + 1) & 0xFFFF
        return self._seq


def _target_positions(steps: ArrayLike) -> tuple[int, int, int, int]:
    arr = np.rint(np.asarray(steps, dtype=float))
    if arr.shape != (4,) or not np.all(np.isfinite(arr)):
        raise ConfigError(f"steps must be 4 finite numbers (microsteps), got {steps!r}")
    if np.any(arr < _I32[0]) or np.any(arr > _I32[1]):
        raise ConfigError(f"steps must be in the int32 range {_I32}, got {arr.tolist()!r}")
    ints = [int(x) for x in arr]
    return (ints[0], ints[1], ints[2], ints[3])


def _nack_reason(code: int) -> str:
    try:
        return codec.NackCode(code).name
    except ValueError:
        return f"code {code}"


def _write_all(ser: Any, frame: bytes, timeout: float) -> None:
    """Write all of ``frame``; :class:`serial.SerialTimeoutException` only if the port stays
    unwritable for ``timeout`` [s] (a device that stopped reading).

    pyserial 3.5's POSIX ``write`` also raises when the write went through but this thread ran
    again only after the timeout (a loaded machine): that is no stall. So on a port with a
    POSIX descriptor (non-blocking, as pyserial opens it) the bytes are written here and the
    timeout counts only while the port is not writable; other ports use their own ``write``.
    """
    fd = getattr(ser, "fd", None)
    if not isinstance(fd, int) or fd < 0:
        ser.write(frame)
        return
    data = memoryview(frame)
    deadline = time.monotonic() + timeout
    while data:
        try:
            data = data[os.write(fd, data) :]
        except BlockingIOError:
            pass
        if data:
            _, ready, _ = select.select([], [fd], [], max(deadline - time.monotonic(), 0.0))
            if not ready:
                raise serial.SerialTimeoutException("Write timeout")
