"""The board's side of on-board control (protocol version 3), for the device emulator.

What ``firmware/arm/softwrist_arm.c`` does on the board, without I/O: the controller clock set
by ``$M`` (``t = t0 + k Ts``, ticks of the board's own clock), the newest camera frame handed to
the next update, the reference segment (:class:`SegmentPath`) the controller previews, and each
update's tendon travel turned into motor targets ``travel_i * steps_per_metre`` (clipped to
the position limits). The exported library takes the travel's tendon path at the reference
pose (its default, as on the rig), clipped to the bending limit less 0.03 rad.
Times in messages are microseconds modulo 2^32: :func:`unwrap_us` takes the one nearest the
board's clock.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from softwrist.control.command import Controller2D, Frame
from softwrist.control.paths import LinePath
from softwrist.control.reference import Reference
from softwrist.export.ctypes_controller import c_controller
from softwrist.export.design import paper_design
from softwrist.hardware import codec
from softwrist.model.actuation import StepperConfig, clip_steps
from softwrist.model.params import WristParams

__all__ = [
    "CONTROL_STOP_BITS",
    "BoardController",
    "OnboardState",
    "SegmentPath",
    "board_controller",
    "unwrap_us",
]

FloatArray = NDArray[np.float64]
_WRAP = 2**32
_QUINTIC_BIT, _QP_FAILED = 1, 2  # SW_FLAG_OUTER, SW_FLAG_QP_FAILED of softwrist.h

#: ``control`` bits that end on-board control in the safe stop: |alpha| beyond the model's range
#: (8), a refused (non-finite or out-of-range) input (16), a reference not set before the MPC
#: ran (32).
CONTROL_STOP_BITS = 8 | 16 | 32


@dataclass(frozen=True, eq=False)
class BoardController:
    """What the board runs in on-board mode.

    Attributes
    ----------
    controller : Controller2D
        The controller (period ``Ts`` [s] of the board's clock).
    B : ndarray, shape (2, N_t)
        Tendon path shortening per curvature [m/rad] (the controller's actuation map).
    pose_bound : float
        The reference pose of the travel is clipped to this bending angle [rad].
    """

    controller: Controller2D
    B: FloatArray
    pose_bound: float = math.pi / 4 - 0.03


def board_controller(
    model: WristParams, gamma: float, alpha_max: float = math.pi / 4
) -> BoardController:
    """The ARM board's controller: the paper design exported in single precision (compiled
    and loaded through ctypes), its travel at the reference pose within ``alpha_max`` less
    0.03 rad."""
    design = paper_design(model, gamma=gamma, pose_bound=alpha_max - 0.03)
    ctrl = c_controller(model, gamma, "single", design=design)
    return BoardController(ctrl, np.asarray(design.alloc.B, dtype=float), alpha_max - 0.03)


def _four(values: ArrayLike) -> FloatArray:
    """The first four values as floats, zero-padded (boards have four motors)."""
    out = np.zeros(4)
    v = np.asarray(values, dtype=float)[:4]
    out[: v.size] = v
    return out


def unwrap_us(stamp_us: int, now_s: float) -> float:
    """The time [s] whose microseconds modulo 2^32 are ``stamp_us``, nearest ``now_s`` [s]."""
    now_us = round(now_s * 1e6)
    delta = (stamp_us - now_us + _WRAP // 2) % _WRAP - _WRAP // 2
    return (now_us + delta) * 1e-6


@dataclass(frozen=True, eq=False)
class SegmentPath:
    """The reference of a :class:`~softwrist.hardware.codec.PathSegment` as a ``PathLike``.

    ``u(t) = start + (goal - start) s(t)``, ``s`` the quintic of
    :class:`~softwrist.control.reference.Reference` from ``t0`` over ``duration`` (a step when
    ``duration`` is 0); curvatures [rad], times [s].
    """

    t0: float
    duration: float
    start: tuple[float, float]
    goal: tuple[float, float]
    _line: LinePath = field(init=False, repr=False)

    @classmethod
    def from_message(cls, msg: codec.PathSegment, now_s: float) -> SegmentPath:
        """The segment of a message received at controller time ``now_s`` [s]."""
        return cls(
            unwrap_us(msg.t0_us, now_s), msg.duration_us * 1e-6,
            (msg.start[0] * 1e-6, msg.start[1] * 1e-6), (msg.goal[0] * 1e-6, msg.goal[1] * 1e-6),
        )  # fmt: skip

    def __post_init__(self) -> None:
        dx, dy = self.goal[0] - self.start[0], self.goal[1] - self.start[1]
        alpha = math.hypot(dx, dy)
        if self.duration > 0:
            ref = Reference(start=0.0, target=alpha, t0=self.t0, duration=self.duration)
        else:
            ref = Reference(kind="step", start=0.0, target=alpha, t0=self.t0)
        object.__setattr__(self, "_line", LinePath(ref, math.atan2(dy, dx)))

    def __call__(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """u [rad], u' [rad/s], u'' [rad/s^2] at the times ``t`` (n,), each (n, 2)."""
        u, ud, udd = self._line(t)
        return u + np.asarray(self.start), ud, udd

    def pose(self, t: float) -> FloatArray:
        """u(t) [rad], shape (2,) (one time, without the rates)."""
        line = self._line
        a = float(line.reference(t)[0])
        return np.array(self.start) + a * np.array([math.cos(line.gamma), math.sin(line.gamma)])


class OnboardState:
    """On-board control from the ``$M`` that started it (module docstring).

    Parameters
    ----------
    board : BoardController
        The board's controller (its ``Ts`` is the tick period [s]); it is reset at rest.
    t_us : int
        Controller time of the first tick [us modulo 2^32], from ``$M``.
    now : float
        The board's clock at ``$M`` [s] (the first tick).
    stepper : StepperConfig
        Steps per metre and position limits of the motors.
    """

    def __init__(
        self, board: BoardController, t_us: int, now: float, stepper: StepperConfig
    ) -> None:
        self.board, self.stepper = board, stepper
        self.controller = controller = board.controller
        self.path = SegmentPath(t_us * 1e-6, 0.0, (0.0, 0.0), (0.0, 0.0))
        self.period = float(controller.Ts)
        self.t0, self.mono0, self.ticks = t_us * 1e-6, now, 0
        self.frame: Frame | None = None
        self.overruns = 0  # ticks lost because the board fell more than max_lag behind
        self.max_lag = 0.02  # [s]
        self.control = 0  # status bits since the last status reply
        self.tensions_mn = (0, 0, 0, 0)
        controller.reset(self.path)

    @property
    def time(self) -> float:
        """Controller time of the next tick [s]."""
        return self.t0 + self.ticks * self.period

    def receive(self, msg: codec.CameraFrame | codec.PathSegment) -> None:
        """Keep a frame for the next update, or follow a new reference segment."""
        if isinstance(msg, codec.CameraFrame):
            u = np.array(msg.u, dtype=float) * 1e-6
            self.frame = Frame(unwrap_us(msg.t_us, self.time), u)
        else:
            self.path = SegmentPath.from_message(msg, self.time)
            self.controller.follow(self.path)

    def run_until(self, now: float, move: Callable[[float], None]) -> Iterator[FloatArray]:
        """Run the ticks due by the board's clock ``now`` [s]; yields each one's motor targets
        [microsteps], after ``move`` brought the motors to the tick's time."""
        behind = math.floor((now - self.mono0) / self.period) - self.ticks
        if behind * self.period > self.max_lag:  # the emulator's thread was held up: the
            skipped = behind - 1  # ticks it missed are lost, as a board's timer loses them
            self.ticks += skipped
            self.overruns += skipped
        while self.mono0 + self.ticks * self.period <= now:
            move(self.mono0 + self.ticks * self.period)
            t = self.time
            cmd = self.controller.update(t, self.frame)
            self.frame = None
            self.ticks += 1
            info = cmd.mpc
            if info is not None:
                bits = int(getattr(info, "flags", _QUINTIC_BIT | (0 if info.ok else _QP_FAILED)))
                self.control |= bits & 0xFF
            travel = np.asarray(cmd.travel, dtype=float)
            if not np.all(np.isfinite(travel)):
                self.control |= 16
                continue
            mn = np.clip(np.rint(np.asarray(cmd.tensions, dtype=float) * 1e3), 0, 65535)
            a, b, c, d = (int(x) for x in _four(mn))
            self.tensions_mn = (a, b, c, d)
            yield _four(clip_steps(travel * self.stepper.steps_per_metre, self.stepper))

    def status(
        self, seq: int, targets: tuple[int, int, int, int], flags: int
    ) -> codec.OnboardStatus:
        """The ``$O`` reply; the accumulated ``control`` bits are cleared."""
        t_us = round(self.time * 1e6) % _WRAP
        bits, self.control = self.control, 0
        limit = 999_999
        clipped = tuple(min(max(p, -limit), limit) for p in targets)
        return codec.OnboardStatus(
            seq, t_us, clipped, self.tensions_mn,  # type: ignore[arg-type]
            flags | int(codec.StatusFlag.ONBOARD), self.overruns & 0xFFFF, bits,
        )  # fmt: skip
