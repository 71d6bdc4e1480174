"""The wrist's serial protocol as pure bytes: typed messages, ``encode`` and an incremental decoder.

A frame is one ASCII line ``$<payload>*<CK>\\n``: a one-letter message type and comma-separated
decimal fields, then the CRC-16/CCITT-FALSE of the payload as four upper-case hex digits. No I/O
happens here. ``docs/protocol.md`` is the specification; the firmware implements the same state
machine.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass, fields
from enum import IntEnum, IntFlag
from typing import ClassVar

from softwrist.errors import ConfigError

__all__ = [
    "DEVICE_TO_HOST",
    "HOST_TO_DEVICE",
    "MAX_FRAME_BYTES",
    "PROTOCOL_VERSION",
    "Banner",
    "Decoder",
    "Disable",
    "EStop",
    "Enable",
    "Hello",
    "HelloReply",
    "Message",
    "Nack",
    "NackCode",
    "Ping",
    "StatusFlag",
    "StatusReply",
    "Target",
    "crc16",
    "encode",
]

PROTOCOL_VERSION = 2
"""Version of the protocol implemented here (sent in the banner and the HELLO reply)."""

MAX_FRAME_BYTES = 96
"""Longest valid frame in bytes, from ``$`` to ``\\n`` inclusive."""

_SEQ = (0, 65535)
_U8 = (0, 255)
_U16 = (0, 65535)
_I32 = (-(2**31), 2**31 - 1)
_INT_RE = re.compile(r"-?[0-9]{1,10}\Z")
_ID_RE = re.compile(r"[A-Za-z0-9._-]{1,24}\Z")


class StatusFlag(IntFlag):
    """Bits of the STATUS ``flags`` field."""

    ENABLED = 1  #: drivers energised, targets are followed
    MOVING = 2  #: at least one motor is not at rest at its target
    WATCHDOG = 4  #: the watchdog disabled the motors (cleared by ENABLE)
    ESTOP = 8  #: emergency stop latched (cleared by ENABLE)
    STALLED = 16  #: a driver reported a stall (drivers with stall detection only)


class NackCode(IntEnum):
    """Reasons in a NACK reply."""

    UNSUPPORTED = 1  #: valid frame of a type the device does not accept
    OUT_OF_RANGE = 2  #: a target is outside the device's position limits


def _crc16_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
        table.append(crc)
    return tuple(table)


_CRC16_TABLE = _crc16_table()


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE of ``data``: x^16 + x^12 + x^5 + 1 (0x1021), init 0xFFFF, no reflection.

    No final XOR. The firmware computes the same bit by bit; this is the byte-table form.

    Parameters
    ----------
    data : bytes
        The payload (between ``$`` and ``*``).

    Returns
    -------
    int
        The checksum in [0, 65535]; ``crc16(b"123456789") == 0x29B1``.
    """
    crc = 0xFFFF
    for byte in data:
        crc = ((crc << 8) & 0xFFFF) ^ _CRC16_TABLE[(crc >> 8) ^ byte]
    return crc


def _check_int(name: str, value: object, bounds: tuple[int, int]) -> None:
    low, high = bounds
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ConfigError(f"{name} must be an integer in [{low}, {high}], got {value!r}")


def _check_positions(value: object) -> None:
    if not isinstance(value, tuple) or len(value) != 4:
        raise ConfigError(f"positions must be a tuple of 4 int32 steps, got {value!r}")
    for p in value:
        _check_int("positions[i]", p, _I32)


@dataclass(frozen=True)
class _SeqMessage:
    """A message whose only field is the sequence number ``seq`` in [0, 65535]."""

    seq: int
    TAG: ClassVar[str] = "?"

    def __post_init__(self) -> None:
        _check_int("seq", self.seq, _SEQ)


@dataclass(frozen=True)
class Hello(_SeqMessage):
    """Host -> device ``$H,seq``: handshake request; answered by :class:`HelloReply`."""

    TAG: ClassVar[str] = "H"


@dataclass(frozen=True)
class Enable(_SeqMessage):
    """Host -> device ``$E,seq``: energise the drivers, clear WATCHDOG and ESTOP; STATUS reply."""

    TAG: ClassVar[str] = "E"


@dataclass(frozen=True)
class Disable(_SeqMessage):
    """Host -> device ``$D,seq``: de-energise the drivers at once; STATUS reply."""

    TAG: ClassVar[str] = "D"


@dataclass(frozen=True)
class EStop(_SeqMessage):
    """Host -> device ``$X,seq``: emergency stop, disable and latch ESTOP; STATUS reply."""

    TAG: ClassVar[str] = "X"


@dataclass(frozen=True)
class Ping(_SeqMessage):
    """Host -> device ``$P,seq``: keep-alive and status request; STATUS reply."""

    TAG: ClassVar[str] = "P"


@dataclass(frozen=True)
class Target(_SeqMessage):
    """Host -> device ``$T,seq,p1,p2,p3,p4``: absolute targets of the 4 motors in microsteps."""

    positions: tuple[int, int, int, int] = (0, 0, 0, 0)
    TAG: ClassVar[str] = "T"

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_positions(self.positions)


@dataclass(frozen=True)
class StatusReply(_SeqMessage):
    """Device -> host ``$S,seq,p1,p2,p3,p4,flags,rx_errors``.

    ``seq`` echoes the request, ``positions`` are the 4 motor positions in microsteps,
    ``flags`` a :class:`StatusFlag` bitfield in [0, 255] and ``rx_errors`` the device's count of
    rejected frames plus stray bytes since boot, modulo 65536.
    """

    positions: tuple[int, int, int, int] = (0, 0, 0, 0)
    flags: int = 0
    rx_errors: int = 0
    TAG: ClassVar[str] = "S"

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_positions(self.positions)
        _check_int("flags", self.flags, _U8)
        _check_int("rx_errors", self.rx_errors, _U16)

    @property
    def enabled(self) -> bool:
        """True if the drivers are energised."""
        return bool(self.flags & StatusFlag.ENABLED)

    @property
    def moving(self) -> bool:
        """True if a motor is not at rest at its target."""
        return bool(self.flags & StatusFlag.MOVING)

    @property
    def watchdog_tripped(self) -> bool:
        """True if the watchdog disabled the motors."""
        return bool(self.flags & StatusFlag.WATCHDOG)

    @property
    def estopped(self) -> bool:
        """True if the emergency stop is latched."""
        return bool(self.flags & StatusFlag.ESTOP)


@dataclass(frozen=True)
class Nack(_SeqMessage):
    """Device -> host ``$N,seq,code``: the request ``seq`` was refused (:class:`NackCode`)."""

    code: int = 0
    TAG: ClassVar[str] = "N"

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_int("code", self.code, _U8)


@dataclass(frozen=True)
class HelloReply(_SeqMessage):
    """Device -> host ``$V,seq,version,firmware_id``: protocol version and firmware identity."""

    version: int = PROTOCOL_VERSION
    firmware_id: str = "unknown"
    TAG: ClassVar[str] = "V"

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_int("version", self.version, _U8)
        _check_id(self.firmware_id)


@dataclass(frozen=True)
class Banner:
    """Device -> host ``$B,version,firmware_id``: sent once when the device has booted."""

    version: int = PROTOCOL_VERSION
    firmware_id: str = "unknown"
    TAG: ClassVar[str] = "B"

    def __post_init__(self) -> None:
        _check_int("version", self.version, _U8)
        _check_id(self.firmware_id)


def _check_id(value: object) -> None:
    if not isinstance(value, str) or not _ID_RE.match(value):
        raise ConfigError(f"firmware_id must match [A-Za-z0-9._-]{{1,24}}, got {value!r}")


Message = (
    Hello | Enable | Disable | EStop | Ping | Target | StatusReply | Nack | HelloReply | Banner
)
"""Any protocol message."""

HOST_TO_DEVICE: tuple[type[Message], ...] = (Hello, Target, Enable, Disable, EStop, Ping)
"""The message types a device accepts (its decoder rejects the others)."""

DEVICE_TO_HOST: tuple[type[Message], ...] = (StatusReply, Nack, HelloReply, Banner)
"""The message types a device sends."""

_TYPES: dict[str, type[Message]] = {cls.TAG: cls for cls in HOST_TO_DEVICE + DEVICE_TO_HOST}


def _flat_fields(msg: Message) -> list[str]:
    out: list[str] = []
    for f in fields(msg):
        value = getattr(msg, f.name)
        out.extend(str(v) for v in value) if isinstance(value, tuple) else out.append(str(value))
    return out


def encode(msg: Message) -> bytes:
    """Encode a message as one frame ``$<payload>*<CK>\\n``.

    Parameters
    ----------
    msg : Message
        Any protocol message (already validated by its constructor).

    Returns
    -------
    bytes
        The frame, at most :data:`MAX_FRAME_BYTES` long.
    """
    payload = ",".join([msg.TAG, *_flat_fields(msg)]).encode("ascii")
    return b"$" + payload + b"*" + f"{crc16(payload):04X}".encode("ascii") + b"\n"


def _parse_int(text: str) -> int:
    if not _INT_RE.match(text):
        raise ValueError(text)
    return int(text)


_FIELD_COUNTS: dict[type[Message], int] = {
    Banner: 2,
    HelloReply: 3,
    Target: 5,
    StatusReply: 7,
    Nack: 2,
}


def _build(tag: str, parts: list[str]) -> Message:
    """Build the message of type ``tag`` from its text fields; ValueError if malformed."""
    cls = _TYPES[tag]
    if len(parts) != _FIELD_COUNTS.get(cls, 1):
        raise ValueError("field count")
    if cls is Banner:
        return Banner(_parse_int(parts[0]), parts[1])
    if cls is HelloReply:
        return HelloReply(_parse_int(parts[0]), _parse_int(parts[1]), parts[2])
    ints = [_parse_int(p) for p in parts]
    if cls is Target or cls is StatusReply:
        return cls(ints[0], (ints[1], ints[2], ints[3], ints[4]), *ints[5:])
    return cls(*ints)  # type: ignore[arg-type]


def _parse_body(body: bytes, tags: frozenset[str]) -> Message | None:
    """Parse the bytes between ``$`` and ``\\n`` (one trailing ``\\r`` allowed); None if invalid.

    A frame of a type not in ``tags`` is invalid.
    """
    if body.endswith(b"\r"):
        body = body[:-1]
    if len(body) < 6 or body[-5:-4] != b"*":
        return None
    payload, check = body[:-5], body[-4:]
    if any(b < 0x20 or b > 0x7E for b in payload) or check != f"{crc16(payload):04X}".encode():
        return None
    tag, *parts = payload.decode("ascii").split(",")
    if tag not in tags:
        return None
    try:
        return _build(tag, parts)
    except ValueError:  # ConfigError is a ValueError too
        return None


class Decoder:
    """Incremental frame decoder: feed any byte chunks, get complete valid messages.

    State machine (identical in the firmware): outside a frame, ``$`` starts one, ``\\r``/``\\n``
    are ignored and every other byte is a stray byte (counted in :attr:`garbage_bytes`). Inside
    a frame, ``\\n`` ends it; a ``$`` abandons the partial frame and starts a new one; a frame
    longer than :data:`MAX_FRAME_BYTES` is abandoned and the rest of its line skipped. Every
    abandoned or invalid frame (bad checksum, bad field, unknown type, a type not accepted)
    counts once in :attr:`rejected_frames`. Nothing raises.

    Parameters
    ----------
    accept : tuple of message types, optional
        The types this receiver accepts; every type by default. A device passes
        :data:`HOST_TO_DEVICE` (its own replies echoed back are then rejected and counted), a
        host :data:`DEVICE_TO_HOST`.

    Attributes
    ----------
    accepted : int
        Valid messages produced.
    rejected_frames : int
        Frames rejected.
    garbage_bytes : int
        Stray bytes outside any frame.
    """

    def __init__(self, accept: tuple[type[Message], ...] | None = None) -> None:
        types = HOST_TO_DEVICE + DEVICE_TO_HOST if accept is None else accept
        self._tags = frozenset(cls.TAG for cls in types)
        self.accepted = 0
        self.rejected_frames = 0
        self.garbage_bytes = 0
        self._buf = bytearray()
        self._state = 0  # 0 idle, 1 in frame, 2 skipping an overlong line

    def feed(self, data: bytes | Iterable[int]) -> list[Message]:
        """Consume a chunk of bytes and return the messages it completed, in order.

        Parameters
        ----------
        data : bytes
            Any number of bytes, possibly splitting frames anywhere.

        Returns
        -------
        list of Message
            The valid messages completed by this chunk.
        """
        out: list[Message] = []
        for byte in bytes(data):
            self._feed_byte(byte, out)
        return out

    def _feed_byte(self, byte: int, out: list[Message]) -> None:
        if byte == 0x24:  # '$'
            if self._state == 1:
                self.rejected_frames += 1
            self._state, self._buf = 1, bytearray()
        elif self._state == 1:
            if byte == 0x0A:
                msg = _parse_body(bytes(self._buf), self._tags)
                self._state, self._buf = 0, bytearray()
                if msg is None:
                    self.rejected_frames += 1
                else:
                    self.accepted += 1
                    out.append(msg)
            elif len(self._buf) >= MAX_FRAME_BYTES - 2:
                self.rejected_frames += 1
                self._state, self._buf = 2, bytearray()
            else:
                self._buf.append(byte)
        elif self._state == 2:
            if byte == 0x0A:
                self._state = 0
        elif byte not in (0x0A, 0x0D):
            self.garbage_bytes += 1
