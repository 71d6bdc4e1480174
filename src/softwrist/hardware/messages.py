"""The wrist protocol's version 2 messages: typed, validated, frozen (no bytes, no I/O).

Every board speaks version 2 (the host sends motor targets): HELLO, ENABLE, DISABLE, ESTOP,
PING, TARGET and the device's STATUS, NACK, HELLO reply and banner. The version 3 messages are
in :mod:`.onboard_messages`, the frames (CRC, ``encode``, the decoder) in :mod:`.codec`, which
also re-exports every message; ``docs/protocol.md`` is the specification.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from enum import IntEnum, IntFlag
from typing import ClassVar

from softwrist.errors import ConfigError

__all__ = [
    "ONBOARD_VERSION",
    "PROTOCOL_VERSION",
    "Banner",
    "Disable",
    "EStop",
    "Enable",
    "Hello",
    "HelloReply",
    "Mode",
    "Nack",
    "NackCode",
    "Ping",
    "StatusFlag",
    "StatusReply",
    "Target",
]

PROTOCOL_VERSION = 2
"""The core version every board speaks; a plain ``$H,seq`` HELLO asks for it."""

ONBOARD_VERSION = 3
"""The version with the on-board controller messages (asked for with ``$H,seq,3``)."""

_SEQ = (0, 65535)
_U8 = (0, 255)
_U16 = (0, 65535)
_I32 = (-(2**31), 2**31 - 1)
_U32 = (0, 2**32 - 1)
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


def _check_id(value: object) -> None:
    if not isinstance(value, str) or not _ID_RE.match(value):
        raise ConfigError(f"firmware_id must match [A-Za-z0-9._-]{{1,24}}, got {value!r}")
