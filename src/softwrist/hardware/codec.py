"""The wrist's serial protocol as pure bytes: typed messages, ``encode`` and an incremental decoder.

A frame is one ASCII line ``$<payload>*<CK>\\n``: a one-letter message type and comma-separated
decimal fields, then the CRC-16/CCITT-FALSE of the payload as four upper-case hex digits. No I/O
happens here. ``docs/protocol.md`` is the specification; the firmware implements the same state
machine.

Version 2 is the core every board speaks (the host sends motor targets). Version 3
(:data:`ONBOARD_VERSION`) adds the on-board controller: camera frames, reference segments, the
mode and the on-board status. It is negotiated by the HELLO's optional version field: a plain
``$H,seq`` is a version 2 host, and a version 3 board then talks version 2 only.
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
    "ONBOARD_TYPES",
    "ONBOARD_VERSION",
    "PROTOCOL_VERSION",
    "Banner",
    "CameraFrame",
    "Decoder",
    "Disable",
    "EStop",
    "Enable",
    "GetStatus",
    "Hello",
    "HelloReply",
    "Message",
    "Mode",
    "Nack",
    "NackCode",
    "OnboardStatus",
    "PathSegment",
    "Ping",
    "SetMode",
    "StatusFlag",
    "StatusReply",
    "Target",
    "crc16",
    "encode",
]

PROTOCOL_VERSION = 2
"""The core version every board speaks; a plain ``$H,seq`` HELLO asks for it."""

ONBOARD_VERSION = 3
"""The version with the on-board controller messages (asked for with ``$H,seq,3``)."""

MAX_FRAME_BYTES = 96
"""Longest valid frame in bytes, from ``$`` to ``\\n`` inclusive."""

_SEQ = (0, 65535)
_U8 = (0, 255)
_U16 = (0, 65535)
_I32 = (-(2**31), 2**31 - 1)
_U32 = (0, 2**32 - 1)
_URAD = (-4_000_000, 4_000_000)  # an angle in microradians, beyond +-pi
_STEPS3 = (-999_999, 999_999)  # on-board targets [microsteps]: 7 characters at most
_INT_RE = re.compile(r"-?[0-9]{1,10}\Z")
_ID_RE = re.compile(r"[A-Za-z0-9._-]{1,24}\Z")


class StatusFlag(IntFlag):
    """Bits of the STATUS ``flags`` field."""

    ENABLED = 1  #: drivers energised, targets are followed
    MOVING = 2  #: at least one motor is not at rest at its target
    WATCHDOG = 4  #: the watchdog disabled the motors (cleared by ENABLE)
    ESTOP = 8  #: emergency stop latched (cleared by ENABLE)
    STALLED = 16  #: a driver reported a stall (drivers with stall detection only)
    ONBOARD = 32  #: version 3: the on-board controller drives the motors


class Mode(IntEnum):
    """Who computes the motor targets (version 3 ``$M``)."""

    HOST_TARGETS = 0  #: the host sends TARGETs (version 2 behaviour)
    ONBOARD = 1  #: the board's controller computes them from frames and references


class NackCode(IntEnum):
    """Reasons in a NACK reply."""

    UNSUPPORTED = 1  #: valid frame of a type the device does not accept
    OUT_OF_RANGE = 2  #: a target is outside the device's position limits
    WRONG_MODE = 3  #: version 3: a TARGET in on-board mode, a frame or segment in host mode
    NO_CONTROLLER = 4  #: version 3: on-board mode asked of a board without a controller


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
    """Host -> device ``$H,seq[,version]``: handshake request; answered by :class:`HelloReply`.

    ``version`` is the highest protocol version the host speaks (None: the version 2 form
    without the field, which means 2); the device answers with the version both will talk.
    """

    version: int | None = None
    TAG: ClassVar[str] = "H"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.version is not None:
            _check_int("version", self.version, _U8)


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


def _check_pair(name: str, value: object, bounds: tuple[int, int]) -> None:
    if not isinstance(value, tuple) or len(value) != 2:
        raise ConfigError(f"{name} must be a tuple of 2 integers, got {value!r}")
    for v in value:
        _check_int(f"{name}[i]", v, bounds)


@dataclass(frozen=True)
class CameraFrame(_SeqMessage):
    """Host -> device ``$C,seq,t_us,ux,uy[,cxx,cxy,cyy]`` (version 3): one tracked frame.

    ``t_us`` is the exposure time in controller time [us] modulo 2^32, ``u`` the curvature
    (ux, uy) [urad], ``cov`` its optional covariance (cxx, cxy, cyy) [urad^2], positive
    semi-definite. Answered by :class:`OnboardStatus`.
    """

    t_us: int = 0
    u: tuple[int, int] = (0, 0)
    cov: tuple[int, int, int] | None = None
    TAG: ClassVar[str] = "C"

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_int("t_us", self.t_us, _U32)
        _check_pair("u", self.u, _URAD)
        if self.cov is not None:
            if not isinstance(self.cov, tuple) or len(self.cov) != 3:
                raise ConfigError(f"cov must be a tuple (cxx, cxy, cyy), got {self.cov!r}")
            cxx, cxy, cyy = self.cov
            _check_int("cov cxx", cxx, _U32)
            _check_int("cov cxy", cxy, _I32)
            _check_int("cov cyy", cyy, _U32)
            if cxy * cxy > cxx * cyy:
                raise ConfigError(f"cov must be positive semi-definite, got {self.cov!r}")


@dataclass(frozen=True)
class PathSegment(_SeqMessage):
    """Host -> device ``$R,seq,t0_us,duration_us,ux0,uy0,ux1,uy1`` (version 3): the reference.

    From ``t0_us`` (controller time [us] modulo 2^32) the reference goes from ``start`` to
    ``goal`` (curvatures [urad]) along the quintic ``s^3 (10 - 15 s + 6 s^2)``,
    ``s = (t - t0) / duration``; it is ``start`` before ``t0`` and ``goal`` after. A
    ``duration_us`` of 0 is a step to the target pose. It replaces the previous segment.
    Answered by :class:`OnboardStatus`.
    """

    t0_us: int = 0
    duration_us: int = 0
    start: tuple[int, int] = (0, 0)
    goal: tuple[int, int] = (0, 0)
    TAG: ClassVar[str] = "R"

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_int("t0_us", self.t0_us, _U32)
        _check_int("duration_us", self.duration_us, (0, 2**31 - 1))
        _check_pair("start", self.start, _URAD)
        _check_pair("goal", self.goal, _URAD)


@dataclass(frozen=True)
class SetMode(_SeqMessage):
    """Host -> device ``$M,seq,mode,t_us`` (version 3): switch :class:`Mode`.

    Entering on-board mode resets the controller at rest and sets the controller clock to
    ``t_us`` [us] (the host's loop time, so frames and segments carry the host's times);
    leaving it holds the motors where they are. Answered by :class:`OnboardStatus`.
    """

    mode: int = 0
    t_us: int = 0
    TAG: ClassVar[str] = "M"

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_int("mode", self.mode, (0, 1))
        _check_int("t_us", self.t_us, _U32)


@dataclass(frozen=True)
class GetStatus(_SeqMessage):
    """Host -> device ``$G,seq`` (version 3): keep-alive; answered by :class:`OnboardStatus`."""

    TAG: ClassVar[str] = "G"


@dataclass(frozen=True)
class OnboardStatus(_SeqMessage):
    """Device -> host ``$O,seq,t_us,s1,s2,s3,s4,f1,f2,f3,f4,flags,overruns,control`` (v3).

    ``t_us`` is the controller time [us] modulo 2^32, ``targets`` the motor targets the
    controller commands [microsteps] (+-999999), ``tensions_mn`` its tendon tensions [mN]
    (0..65535), ``flags`` the :class:`StatusFlag` bits, ``overruns`` the 1 kHz updates that
    missed their tick since on-board mode began (modulo 65536), ``control`` the controller's
    status bits of its last update (the exported library's ``SW_STATUS_*``).
    """

    t_us: int = 0
    targets: tuple[int, int, int, int] = (0, 0, 0, 0)
    tensions_mn: tuple[int, int, int, int] = (0, 0, 0, 0)
    flags: int = 0
    overruns: int = 0
    control: int = 0
    TAG: ClassVar[str] = "O"

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_int("t_us", self.t_us, _U32)
        for name, value, bounds in (("targets", self.targets, _STEPS3),
                                    ("tensions_mn", self.tensions_mn, _U16)):  # fmt: skip
            if not isinstance(value, tuple) or len(value) != 4:
                raise ConfigError(f"{name} must be a tuple of 4 integers, got {value!r}")
            for v in value:
                _check_int(f"{name}[i]", v, bounds)
        _check_int("flags", self.flags, _U8)
        _check_int("overruns", self.overruns, _U16)
        _check_int("control", self.control, _U8)


def _check_id(value: object) -> None:
    if not isinstance(value, str) or not _ID_RE.match(value):
        raise ConfigError(f"firmware_id must match [A-Za-z0-9._-]{{1,24}}, got {value!r}")


Message = (
    Hello
    | Enable
    | Disable
    | EStop
    | Ping
    | Target
    | StatusReply
    | Nack
    | HelloReply
    | Banner
    | CameraFrame
    | PathSegment
    | SetMode
    | GetStatus
    | OnboardStatus
)
"""Any protocol message."""

ONBOARD_TYPES: tuple[type[Message], ...] = (CameraFrame, PathSegment, SetMode, GetStatus)
"""The host -> device types of version 3 (a device that talks version 2 rejects them)."""

HOST_TO_DEVICE: tuple[type[Message], ...] = (
    Hello, Target, Enable, Disable, EStop, Ping, *ONBOARD_TYPES
)  # fmt: skip
"""The message types a device accepts (its decoder rejects the others)."""

DEVICE_TO_HOST: tuple[type[Message], ...] = (StatusReply, Nack, HelloReply, Banner, OnboardStatus)
"""The message types a device sends."""

_TYPES: dict[str, type[Message]] = {cls.TAG: cls for cls in HOST_TO_DEVICE + DEVICE_TO_HOST}


def _flat_fields(msg: Message) -> list[str]:
    out: list[str] = []
    for f in fields(msg):
        value = getattr(msg, f.name)
        if value is None:  # an optional trailing field left out
            continue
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


_FIELD_COUNTS: dict[type[Message], tuple[int, ...]] = {
    Hello: (1, 2),
    Banner: (2,),
    HelloReply: (3,),
    Target: (5,),
    StatusReply: (7,),
    Nack: (2,),
    CameraFrame: (4, 7),
    PathSegment: (7,),
    SetMode: (3,),
    OnboardStatus: (13,),
}


def _build(tag: str, parts: list[str]) -> Message:
    """Build the message of type ``tag`` from its text fields; ValueError if malformed."""
    cls = _TYPES[tag]
    if len(parts) not in _FIELD_COUNTS.get(cls, (1,)):
        raise ValueError("field count")
    if cls is Banner:
        return Banner(_parse_int(parts[0]), parts[1])
    if cls is HelloReply:
        return HelloReply(_parse_int(parts[0]), _parse_int(parts[1]), parts[2])
    n = [_parse_int(p) for p in parts]
    if cls is Target or cls is StatusReply:
        return cls(n[0], (n[1], n[2], n[3], n[4]), *n[5:])
    if cls is CameraFrame:
        return CameraFrame(n[0], n[1], (n[2], n[3]), (n[4], n[5], n[6]) if len(n) == 7 else None)
    if cls is PathSegment:
        return PathSegment(n[0], n[1], n[2], (n[3], n[4]), (n[5], n[6]))
    if cls is OnboardStatus:
        return OnboardStatus(n[0], n[1], (n[2], n[3], n[4], n[5]), (n[6], n[7], n[8], n[9]),
                             n[10], n[11], n[12])  # fmt: skip
    return cls(*n)  # type: ignore[arg-type]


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
