"""The wrist protocol's version 3 messages, for the controller on the board (no bytes, no I/O).

Negotiated by HELLO (:data:`~.messages.ONBOARD_VERSION`): the camera frame ``$C``, the
reference segment ``$R``, the mode ``$M``, the status request ``$G`` and the board's on-board
status ``$O``. Re-exported by :mod:`.codec`; ``docs/protocol.md`` is the specification.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from softwrist.errors import ConfigError
from softwrist.hardware.messages import _I32, _U8, _U16, _U32, _check_int, _SeqMessage

__all__ = ["CameraFrame", "GetStatus", "OnboardStatus", "PathSegment", "SetMode"]

_URAD = (-4_000_000, 4_000_000)  # an angle in microradians, beyond +-pi
_STEPS3 = (-999_999, 999_999)  # on-board targets [microsteps]: 7 characters at most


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
    flags since the previous status (the low 8 of the exported library's ``SW_FLAG_*``).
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
