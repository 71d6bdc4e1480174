"""The wrist's serial protocol as pure bytes: typed messages, ``encode`` and an incremental decoder.

A frame is one ASCII line ``$<payload>*<CK>\\n``: a one-letter message type and comma-separated
decimal fields, then the CRC-16/CCITT-FALSE of the payload as four upper-case hex digits. No I/O
happens here. ``docs/protocol.md`` is the specification; the firmware implements the same state
machine. The messages are defined in :mod:`.messages` (version 2) and :mod:`.onboard_messages`
(version 3) and importable from here.

Version 2 is the core every board speaks (the host sends motor targets). Version 3
(:data:`ONBOARD_VERSION`) adds the on-board controller: camera frames, reference segments, the
mode and the on-board status. It is negotiated by the HELLO's optional version field: a plain
``$H,seq`` is a version 2 host, and a version 3 board then talks version 2 only.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import fields

from softwrist.hardware.command_messages import UserCommand
from softwrist.hardware.messages import (
    ONBOARD_VERSION,
    PROTOCOL_VERSION,
    Banner,
    Disable,
    Enable,
    EStop,
    Hello,
    HelloReply,
    Mode,
    Nack,
    NackCode,
    Ping,
    StatusFlag,
    StatusReply,
    Target,
)
from softwrist.hardware.onboard_messages import (
    CameraFrame,
    GetStatus,
    OnboardStatus,
    PathSegment,
    SetMode,
)

__all__ = [
    "DEVICE_TO_HOST",
    "FRONT_END_TO_HOST",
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
    "UserCommand",
    "crc16",
    "encode",
]

MAX_FRAME_BYTES = 96
"""Longest valid frame in bytes, from ``$`` to ``\\n`` inclusive."""

_INT_RE = re.compile(r"-?[0-9]{1,10}\Z")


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
    | UserCommand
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

FRONT_END_TO_HOST: tuple[type[Message], ...] = (UserCommand,)
"""The types an EMG front-end sends the host (``$U``, :mod:`.command_messages`); a wrist board
rejects them like any type it does not accept."""
_TYPES: dict[str, type[Message]] = {
    cls.TAG: cls for cls in HOST_TO_DEVICE + DEVICE_TO_HOST + FRONT_END_TO_HOST
}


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
    UserCommand: (4,),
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
        The types this receiver accepts; every wrist type by default (those of
        :data:`HOST_TO_DEVICE` and :data:`DEVICE_TO_HOST`). A device passes
        :data:`HOST_TO_DEVICE` (its own replies echoed back are then rejected and counted), a
        host :data:`DEVICE_TO_HOST`, a host's reader of an EMG front-end
        :data:`FRONT_END_TO_HOST`.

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
