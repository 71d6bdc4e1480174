"""The live-command frame ``$U`` of the wrist protocol: a command from an EMG front-end.

A myoelectric front-end (two or more EMG channels and a proportional decoder, on a board of its
own or a second port of the wrist's) sends the host the user's command, one frame each time it
decodes one: a target pose or a velocity command in (ux, uy). It uses the protocol's framing
and CRC-16 (:mod:`.codec`); the host stamps each frame with its arrival on the loop's clock
(:class:`~softwrist.control.live_command.LiveCommands`). No reply: the front-end streams and
the host never writes to it. Re-exported by :mod:`.codec`; ``docs/protocol.md`` is the
specification and ``docs/live.md`` the user's page.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from softwrist.hardware.messages import _check_int, _SeqMessage

__all__ = ["URAD_MAX", "UserCommand"]

URAD_MAX = 4_000_000  #: largest |ux|, |uy| of a frame [urad or urad/s]


@dataclass(frozen=True)
class UserCommand(_SeqMessage):
    """Front-end -> host ``$U,seq,kind,ux,uy``: one live command.

    ``kind`` 0 is a target pose (``ux, uy`` [urad]), 1 a velocity command (``ux, uy``
    [urad/s]); each within +-:data:`URAD_MAX`. ``seq`` counts the front-end's frames (mod
    65536): a gap is a lost frame.
    """

    kind: int = 0
    ux: int = 0
    uy: int = 0
    TAG: ClassVar[str] = "U"

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_int("kind", self.kind, (0, 1))
        _check_int("ux", self.ux, (-URAD_MAX, URAD_MAX))
        _check_int("uy", self.uy, (-URAD_MAX, URAD_MAX))
