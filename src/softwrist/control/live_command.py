"""Live commands: target poses and velocity commands, in (ux, uy), arriving with no preview.

A live source (a Python caller, a ROS 2 topic, an EMG front-end on a serial line, a recorded
command file) gives the wrist commands as they come, each a :class:`LiveCommand` stamped
with its arrival time on the loop's clock:

* ``"pose"``: a target pose u* (2,) [rad], held until the next command. With a
  :class:`~softwrist.control.target_shaper.TargetShaper` (``shaper``, its bounds from
  :func:`~softwrist.control.target_shaper.shaper_limits`) the path from then on is the
  shaper's jerk-limited plan to it, started from the path's own state (u, u', u'') at t_k, so
  a replan or a switch from a velocity command is continuous in position, rate and
  acceleration (``docs/shaper.md``); without one the path steps to it (what the user wants,
  not a motion);
* ``"velocity"``: a rate w (2,) [rad/s] in force until the next command, integrated,

      u(t) = u_k + w_k (t - t_k),  t_k <= t < t_{k+1},

  from the pose the path is at when it arrives, and held where it meets the bending limit
  |u| = ``bend_max`` (the part of the rate along the limit is not followed: the pose stops at
  the limit, radially scaled back to it).

:class:`LiveCommands` is the :class:`~softwrist.control.command.PathLike` of those commands:
the past as it happened, the present pose and rate, and beyond the newest command what a live
source can know: after a velocity command :meth:`future` (the rate carried on by default), and
it says it is live (:class:`~softwrist.control.live_preview.LiveSource`) so the designs
preview its present pose held; after a shaped pose the shaper's plan, a known near future, and
it says it is not live, so the designs preview that plan like any path. A lock makes
:meth:`push` and the path's evaluation safe from a source thread while the loop reads.

Its memory is bounded: it keeps the newest ``keep`` segments (one a command at its own time;
:data:`~softwrist.control.target_shaper.HISTORY` by default) and its shaper the plans of those,
because its readers only ask for the present and after it (the designs' preview reaches
forward from now, a loop's log reads the present). It answers for any time from the start of
the oldest segment it holds; an earlier one, once a segment was let go, is a ConfigError. A
run that wants the whole reference afterwards records it as it goes
(:func:`~softwrist.simulation.rig_loop.simulate_rig` does; ``docs/live.md``, "Bounded
memory").
"""

from __future__ import annotations

import bisect
import math
import threading
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from softwrist.control.target_shaper import HISTORY, TargetShaper, shaper_limits
from softwrist.errors import ConfigError
from softwrist.model.actuation import StepperConfig, TendonSpringConfig
from softwrist.model.params import WristParams

__all__ = ["COMMAND_KINDS", "CommandKind", "LiveCommand", "LiveCommands", "shaped_commands"]

FloatArray = NDArray[np.float64]
Triple = tuple[FloatArray, FloatArray, FloatArray]
CommandKind = Literal["pose", "velocity"]
COMMAND_KINDS: tuple[CommandKind, ...] = ("pose", "velocity")


@dataclass(frozen=True, eq=False)
class LiveCommand:
    """One command (module docstring).

    Attributes
    ----------
    t : float
        Arrival time on the loop's clock [s].
    kind : {"pose", "velocity"}
        A target pose or a velocity command.
    u : tuple of float
        (ux, uy): the pose [rad] or the rate [rad/s].
    """

    t: float
    kind: CommandKind
    u: tuple[float, float]

    def __post_init__(self) -> None:
        if self.kind not in COMMAND_KINDS:
            raise ConfigError(f"command kind {self.kind!r}; allowed: pose, velocity")
        values = (self.t, *self.u)
        if len(self.u) != 2 or not all(math.isfinite(float(v)) for v in values):
            raise ConfigError(f"command t = {self.t!r}, u = {self.u!r}: finite (t, ux, uy)")


class LiveCommands:
    """The path of the live commands received so far (module docstring).

    Parameters
    ----------
    bend_max : float
        Largest |u| [rad] the path reaches, in (0, pi).
    start : array_like, shape (2,)
        Pose at t = 0 [rad].
    shaper : TargetShaper or None
        What a target pose is followed with (None: a step to it); its ``bend_max`` must not
        exceed the path's, and it must keep at least ``keep`` plans. The path resets it and
        commands it; share it with nothing else.
    keep : int
        Segments kept, >= 2: the newest ``keep`` (module docstring).
    """

    def __init__(
        self,
        bend_max: float,
        start: ArrayLike = (0.0, 0.0),
        shaper: TargetShaper | None = None,
        keep: int = HISTORY,
    ) -> None:
        if not 0.0 < bend_max < math.pi:
            raise ConfigError(f"bend_max = {bend_max!r} rad must be in (0, pi)")
        if not (isinstance(keep, int) and keep >= 2):
            raise ConfigError(f"live path keep = {keep!r} segments must be an integer >= 2")
        if shaper is not None and shaper.keep < keep:
            raise ConfigError(
                f"the shaper keeps {shaper.keep} plans, fewer than the live path's {keep} segments"
            )
        self.keep = keep
        if shaper is not None and shaper.limits.bend_max > bend_max + 1e-12:
            raise ConfigError(
                f"the shaper's bend_max = {shaper.limits.bend_max!r} rad exceeds the live "
                f"path's {bend_max!r} rad"
            )
        self.bend_max = float(bend_max)
        self.shaper = shaper
        self.start = self._limit(np.asarray(start, dtype=float).reshape(2).copy())
        self._lock = threading.Lock()
        self.reset()

    @property
    def live(self) -> bool:
        """True: the values after the newest command are not a preview (False while a target
        pose's shaped plan is in force: the plan is the path's known near future)."""
        return not self._shaped[-1]

    def reset(self) -> None:
        """Back at the start pose at t = 0, no command (the shaper too)."""
        with self._lock:
            self._t = [0.0]
            self._u = [self.start.copy()]
            self._w = [np.zeros(2)]
            self._shaped = [False]  # a segment whose values are the shaper's plan
            self._dropped = False  # segments before the oldest held were let go
            self._arrived = 0.0  # the newest command's time
            self.received = 0  #: commands pushed since the reset
            self.latest: LiveCommand | None = None  #: the newest command as received
            if self.shaper is not None:
                self.shaper.reset()

    def _limit(self, u: FloatArray) -> FloatArray:
        a = math.hypot(float(u[0]), float(u[1]))
        return u * (self.bend_max / a) if a > self.bend_max else u

    def push(self, command: LiveCommand) -> None:
        """Take ``command`` (thread-safe). One stamped before the newest takes effect at the
        newest's time (sources on several threads may stamp a few microseconds apart); one at
        the newest's time replaces it (the path goes on from the state before it)."""
        value = np.asarray(command.u, dtype=float).reshape(2)
        with self._lock:
            t = max(float(command.t), self._arrived)
            self._arrived, self.latest = t, command
            if self._t[-1] == t:  # the newest lasted no time (one cycle's pushes): replaced
                if len(self._t) > 1:
                    del self._t[-1], self._u[-1], self._w[-1], self._shaped[-1]
                else:
                    self._u[0], self._w[0], self._shaped[0] = self.start.copy(), np.zeros(2), False
            u, ud, udd = (x[0] for x in self._evaluate(np.array([t]), future=False))
            self.received += 1
            if command.kind == "velocity":
                self._append(t, u, value.copy(), shaped=False)
            elif self.shaper is None:
                self._append(t, self._limit(value.copy()), np.zeros(2), shaped=False)
            else:
                self.shaper.command(t, value, state=(u, ud, udd))
                self._append(t, u, np.zeros(2), shaped=True)

    def _append(self, t: float, u: FloatArray, w: FloatArray, shaped: bool) -> None:
        if t == self._t[-1]:
            self._u[-1], self._w[-1], self._shaped[-1] = u, w, shaped
            return
        self._t.append(t)
        self._u.append(u)
        self._w.append(w)
        self._shaped.append(shaped)
        if len(self._t) > self.keep:
            del self._t[0], self._u[0], self._w[0], self._shaped[0]
            self._dropped = True
            if self.shaper is not None:  # and the plans of no segment held
                self.shaper.forget(self._t[0])

    @property
    def held(self) -> int:
        """Segments held now (at most :attr:`keep`)."""
        with self._lock:
            return len(self._t)

    @property
    def held_since(self) -> float:
        """The earliest time [s] the path answers for: the oldest segment's start once one was
        let go, else -inf (from the start on)."""
        with self._lock:
            return self._t[0] if self._dropped else -math.inf

    def pose(self, t: float, u: ArrayLike) -> None:
        """A target pose (ux, uy) [rad] arriving at ``t`` [s] (:meth:`push`)."""
        ux, uy = (float(v) for v in np.asarray(u, dtype=float).reshape(2))
        self.push(LiveCommand(t, "pose", (ux, uy)))

    def velocity(self, t: float, w: ArrayLike) -> None:
        """A velocity command (ux', uy') [rad/s] arriving at ``t`` [s] (:meth:`push`)."""
        wx, wy = (float(v) for v in np.asarray(w, dtype=float).reshape(2))
        self.push(LiveCommand(t, "velocity", (wx, wy)))

    @property
    def now(self) -> tuple[float, FloatArray, FloatArray]:
        """(time of the newest command [s], pose then (2,) [rad], its rate (2,) [rad/s])."""
        with self._lock:
            t = self._arrived
            u, ud, _ = self._evaluate(np.array([t]), future=False)
            return t, u[0], ud[0]

    def future(self, tau: FloatArray, rate: FloatArray) -> FloatArray:
        """The rate [rad/s] the path assumes beyond the newest velocity command, (n, 2), for
        times ``tau`` [s] after it with the command's ``rate`` (n, 2): the rate itself (a
        velocity command is in force until the next one arrives)."""
        return rate

    def __call__(self, t: ArrayLike) -> Triple:
        """u, u', u'' (n, 2) [rad, rad/s, rad/s^2] at the times ``t`` (n,) [s]."""
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        with self._lock:
            return self._evaluate(tt)

    def _evaluate(self, tt: FloatArray, future: bool = True) -> Triple:
        """:meth:`__call__` with the lock held; ``future`` False: the newest velocity command
        in force up to ``tt`` (what happened by a new command's arrival), not :meth:`future`."""
        if self._dropped and tt.size and float(tt.min()) < self._t[0]:
            raise ConfigError(
                f"t = {float(tt.min())!r} s is before the live path's oldest segment held, at "
                f"{self._t[0]!r} s (it keeps its last {self.keep})"
            )
        n = len(self._t)  # the segment in force at each time, found in O(log n)
        idx = [min(max(bisect.bisect_right(self._t, x) - 1, 0), n - 1) for x in tt.tolist()]
        i = np.array(idx, dtype=np.intp)
        tau = np.maximum(tt - np.array([self._t[j] for j in idx], dtype=float), 0.0)
        us = np.array([self._u[j] for j in idx], dtype=float).reshape(-1, 2)
        rate = np.array([self._w[j] for j in idx], dtype=float).reshape(-1, 2)
        last = (i == n - 1) & (future and not self._shaped[-1])
        if np.any(last):
            rate = rate.copy()
            rate[last] = self.future(tau[last], rate[last])
        u = us + rate * tau[:, None]
        a = np.hypot(u[:, 0], u[:, 1])
        over = a > self.bend_max
        u[over] *= (self.bend_max / a[over])[:, None]
        rate = np.where(over[:, None], 0.0, rate)
        acc = np.zeros_like(u)
        shaped = np.array([self._shaped[j] for j in idx], dtype=bool)
        if np.any(shaped):
            assert self.shaper is not None
            su, sud, sudd = self.shaper(tt[shaped])
            u[shaped], rate[shaped], acc[shaped] = su, sud, sudd
        return u, np.asarray(rate, dtype=float), acc


def shaped_commands(
    model: WristParams,
    stepper: StepperConfig,
    spring: TendonSpringConfig,
    bend_max: float,
    start: ArrayLike = (0.0, 0.0),
    keep: int = HISTORY,
) -> LiveCommands:
    """The live path of a run: its target poses followed by a
    :class:`~softwrist.control.target_shaper.TargetShaper` whose bounds
    :func:`~softwrist.control.target_shaper.shaper_limits` derives from ``model`` (the wrist,
    its hand), the ``stepper`` motors and the ``spring`` tendons, both limited to ``bend_max``
    [rad]; ``start`` (2,) [rad] the pose at t = 0; ``keep`` the segments (and plans) held."""
    limits = shaper_limits(model, stepper, spring, bend_max=bend_max)
    return LiveCommands(bend_max, start, shaper=TargetShaper(limits, start, keep=keep), keep=keep)
