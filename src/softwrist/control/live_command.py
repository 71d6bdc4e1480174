"""Live commands: target poses and velocity commands, in (ux, uy), arriving with no preview.

A live source (a Python caller, a ROS 2 topic, an EMG front-end on a serial line, a recorded
command file) gives the wrist commands as they come, each a :class:`LiveCommand` stamped
with its arrival time on the loop's clock:

* ``"pose"``: a target pose u* (2,) [rad], held until the next command: the path steps to it
  (what the user wants, not a motion; a shaper between the command and the design makes the
  motion of it) or, with ``pose_rate`` v [rad/s], goes to it in a straight line at that speed,

      u(t) = u_k + min(v (t - t_k), d) (u* - u_k) / d,   d = |u* - u_k|,

  then holds it (a stepper-driven wrist answers a 0.4 rad step with a ringing the ramp
  avoids: ``docs/live.md``);
* ``"velocity"``: a rate w (2,) [rad/s] in force until the next command, integrated,

      u(t) = u_k + w_k (t - t_k),  t_k <= t < t_{k+1},

  and held where it meets the bending limit |u| = ``bend_max`` (the part of the rate along
  the limit is not followed: the pose stops at the limit, radially scaled back to it).

:class:`LiveCommands` is the :class:`~softwrist.control.command.PathLike` of those commands:
the past as it happened (piecewise linear), the present pose and rate, and beyond the newest
command what a live source can know, :meth:`future` (held by default); it says it is live
(:class:`~softwrist.control.live_preview.LiveSource`) so the designs preview it held. A lock
makes :meth:`push` and the path's evaluation safe from a source thread while the loop reads.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from softwrist.errors import ConfigError

__all__ = ["COMMAND_KINDS", "CommandKind", "LiveCommand", "LiveCommands"]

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
    pose_rate : float or None
        Speed [rad/s] at which a target pose is approached (None: a step to it).
    """

    def __init__(
        self, bend_max: float, start: ArrayLike = (0.0, 0.0), pose_rate: float | None = None
    ) -> None:
        if not 0.0 < bend_max < math.pi:
            raise ConfigError(f"bend_max = {bend_max!r} rad must be in (0, pi)")
        if pose_rate is not None and not (math.isfinite(pose_rate) and pose_rate > 0):
            raise ConfigError(f"pose_rate = {pose_rate!r} rad/s must be finite and > 0")
        self.bend_max = float(bend_max)
        self.pose_rate = pose_rate
        self.start = self._limit(np.asarray(start, dtype=float).reshape(2).copy())
        self._lock = threading.Lock()
        self.reset()

    @property
    def live(self) -> bool:
        """True: the values after the newest command are not a preview."""
        return True

    def reset(self) -> None:
        """Back at the start pose at t = 0, no command."""
        with self._lock:
            self._t = [0.0]
            self._u = [self.start.copy()]
            self._w = [np.zeros(2)]
            self._arrived = 0.0  # the newest command's time
            self.received = 0  #: commands pushed since the reset
            self.latest: LiveCommand | None = None  #: the newest command as received

    def _limit(self, u: FloatArray) -> FloatArray:
        a = math.hypot(float(u[0]), float(u[1]))
        return u * (self.bend_max / a) if a > self.bend_max else u

    def push(self, command: LiveCommand) -> None:
        """Take ``command`` (thread-safe). One stamped before the newest takes effect at the
        newest's time (sources on several threads may stamp a few microseconds apart); it
        ends a pose's approach still under way."""
        value = np.asarray(command.u, dtype=float).reshape(2)
        with self._lock:
            t = max(float(command.t), self._arrived)
            self._arrived, self.latest = t, command
            while len(self._t) > 1 and self._t[-1] > t:  # a planned arrival not yet reached
                del self._t[-1], self._u[-1], self._w[-1]
            i = len(self._t) - 1
            u = self._limit(self._u[i] + self._w[i] * (t - self._t[i]))
            self.received += 1
            if command.kind == "velocity":
                self._append(t, u, value.copy())
                return
            goal = self._limit(value.copy())
            d = math.hypot(*(goal - u))
            if self.pose_rate is None or d == 0.0:
                self._append(t, goal, np.zeros(2))
                return
            self._append(t, u, (goal - u) * (self.pose_rate / d))
            self._append(t + d / self.pose_rate, goal, np.zeros(2))

    def _append(self, t: float, u: FloatArray, w: FloatArray) -> None:
        if t == self._t[-1]:
            self._u[-1], self._w[-1] = u, w
            return
        self._t.append(t)
        self._u.append(u)
        self._w.append(w)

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
            i = max(k for k, tk in enumerate(self._t) if tk <= t)
            u = self._limit(self._u[i] + self._w[i] * (t - self._t[i]))
            return t, u, self._w[i].copy()

    def future(self, tau: FloatArray, rate: FloatArray) -> FloatArray:
        """The rate [rad/s] the path assumes beyond the newest command, (n, 2), for times
        ``tau`` [s] after it with the command's ``rate`` (n, 2): the rate itself (a velocity
        command is in force until the next one arrives)."""
        return rate

    def __call__(self, t: ArrayLike) -> Triple:
        """u, u', u'' (n, 2) [rad, rad/s, rad/s^2] at the times ``t`` (n,) [s]."""
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        with self._lock:
            ts, us, ws = np.asarray(self._t), np.asarray(self._u), np.asarray(self._w)
        i = np.clip(np.searchsorted(ts, tt, side="right") - 1, 0, len(ts) - 1)
        tau = np.maximum(tt - ts[i], 0.0)
        rate = ws[i]
        last = i == len(ts) - 1
        if np.any(last):
            rate = rate.copy()
            rate[last] = self.future(tau[last], rate[last])
        u = us[i] + rate * tau[:, None]
        a = np.hypot(u[:, 0], u[:, 1])
        over = a > self.bend_max
        u[over] *= (self.bend_max / a[over])[:, None]
        rate = np.where(over[:, None], 0.0, rate)
        return u, np.asarray(rate, dtype=float), np.zeros_like(u)
