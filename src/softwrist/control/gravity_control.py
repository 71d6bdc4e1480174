"""The robust design under gravity: feed-forward, the two modes and the holdable clamp.

:class:`GravityControl` wraps a :class:`~softwrist.control.robust.RobustController` (a
:class:`~softwrist.control.command.Controller2D` itself). Every step it reads the socket's
IMU through a ``source(t) -> (gravity (3,) [m/s^2], gyro (3,) [rad/s])`` (both in the socket
frame: gravity is minus the accelerometer's specific force, or the estimator's gravity), then

1. gives the gravity, the held mass and the socket's rate w and its derivative w' (the gyro
   differenced, low-passed over :data:`RATE_FILTER_S`) to the controller's feed-forward
   (:class:`~softwrist.control.gravity_feedforward.GravityFeedforward`, when the design was
   built with ``gravity_feedforward``): gravity and the forces of the forearm's turning;
2. turns the user's reference into the bend to hold: ``"relative"`` holds the wrist's bend
   against the forearm (the reference is the bend); ``"hand-level"`` holds the hand's tilt in
   the world (:mod:`softwrist.control.hand_level`: the reference bend at the forearm's starting
   orientation fixes the tilt, the bend follows the measured gravity, turned by the socket's
   gyro between readings and over the MPC's preview and pulled to the accelerometer over
   :data:`LEVEL_FILTER_S`);
3. clamps that bend to the holdable set at the measured gravity and mass
   (:class:`~softwrist.control.holdable_clamp.HoldableClamp`), so that a target the tendons
   cannot hold ends at the nearest holdable pose instead of saturating a tendon.

What the reference became is logged per MPC step (:attr:`log`: time, the bend held, whether
it was clamped) and summed up in :meth:`report`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from softwrist.control.command import Command, Frame, PathLike
from softwrist.control.gravity_feedforward import GravityFeedforward
from softwrist.control.hand_level import hand_tilt, level_bend, predict_gravity
from softwrist.control.holdable_clamp import HoldableClamp
from softwrist.control.robust import RobustController
from softwrist.errors import ConfigError

__all__ = ["MODES", "GravityControl", "GravityReport", "GravitySource"]

FloatArray = NDArray[np.float64]
#: The socket's reading at a time [s]: gravity (3,) [m/s^2] and angular rate (3,) [rad/s].
GravitySource = Callable[[float], tuple[FloatArray, FloatArray]]
#: The reference modes: the bend against the forearm, or the hand's tilt in the world.
MODES = ("relative", "hand-level")
_H = 1e-3  # [s] the difference step of the derived reference's rate
#: Time constant of the low-pass on the differenced gyro, w' [s].
RATE_FILTER_S = 0.02
#: Time constant [s] with which hand-level's gravity follows the accelerometer, between
#: readings turned by the gyro (a complementary filter: the reading's noise averaged, no lag
#: from the turn).
LEVEL_FILTER_S = 0.05


@dataclass(frozen=True)
class GravityReport:
    """What the reference became over a run.

    Attributes
    ----------
    t : ndarray, shape (K,)
        MPC step times [s].
    u_ref : ndarray, shape (K, 2)
        The bend held at each (after the mode and the clamp) [rad].
    clamped : ndarray of bool, shape (K,)
        Whether the clamp changed it.
    shortfall : ndarray, shape (K,)
        How far the asked bend was beyond the holdable set [rad].
    """

    t: FloatArray
    u_ref: FloatArray
    clamped: NDArray[np.bool_]
    shortfall: FloatArray

    @property
    def clamped_time(self) -> float:
        """Time the reference was clamped [s] (MPC steps clamped times their period)."""
        if self.t.size < 2:
            return 0.0
        return float(np.count_nonzero(self.clamped) * np.median(np.diff(self.t)))

    @property
    def max_shortfall(self) -> float:
        """The largest clamp [rad]."""
        return float(self.shortfall.max()) if self.shortfall.size else 0.0


class GravityControl:
    """A robust design with the gravity feed-forward, a mode and the clamp (module docstring).

    Parameters
    ----------
    controller : RobustController
        The design (its ``gravity`` hook set, or not: then only the mode and the clamp act).
    source : callable
        ``source(t)`` -> (gravity (3,) [m/s^2], gyro (3,) [rad/s]) in the socket frame.
    mode : {"relative", "hand-level"}
        What the reference means (module docstring).
    clamp : HoldableClamp or None
        The holdable clamp (None: off).
    held_mass : float
        The held object's mass [kg] (the estimator's, or known).
    """

    def __init__(
        self,
        controller: RobustController,
        source: GravitySource,
        mode: str = "relative",
        clamp: HoldableClamp | None = None,
        held_mass: float = 0.0,
    ) -> None:
        if mode not in MODES:
            raise ConfigError(f"gravity mode {mode!r} is unknown; allowed: {', '.join(MODES)}")
        self.inner = controller
        self.Ts = controller.Ts
        self.source = source
        self.mode = mode
        self.clamp = clamp
        self.load = controller.gravity or GravityFeedforward(controller.model)
        self.held_mass = float(held_mass)
        self._user: PathLike | None = None
        self._g0 = np.zeros(3)
        self._w = np.zeros(3)
        self._wd = np.zeros(3)
        self._w_seen = False
        self._level_g = np.zeros(3)
        self._t = 0.0
        self.log: list[tuple[float, float, float, bool, float]] = []

    def _read(self, t: float) -> None:
        g, w = self.source(t)
        w = np.asarray(w, dtype=float)
        dt = float(t) - self._t
        if self._w_seen and dt > 0:
            k = dt / (RATE_FILTER_S + dt)
            self._wd = self._wd + k * ((w - self._w) / dt - self._wd)
            # the level's gravity: turned with the gyro, pulled to the reading over LEVEL_FILTER_S
            ahead = predict_gravity(self._level_g, 0.5 * (w + self._w), [dt])[0]
            self._level_g = ahead + dt / (LEVEL_FILTER_S + dt) * (np.asarray(g, float) - ahead)
        else:
            self._level_g = np.asarray(g, dtype=float).copy()
        self._w_seen = True
        self.load.measure(g, self.held_mass, w, self._wd)
        self._w, self._t = w, float(t)

    def reset(self, path: PathLike) -> None:
        """Start at rest on the path's start (the first reading fixes the hand-level tilt)."""
        self._user = path
        self.log = []
        self._wd, self._w_seen, self._t = np.zeros(3), False, 0.0
        self._read(0.0)
        self._g0 = self._level_g.copy()
        self.inner.reset(self.reference)

    def follow(self, path: PathLike) -> None:
        """Follow ``path`` from the next MPC step on."""
        self._user = path

    @property
    def wants_gyro(self) -> bool:
        """Whether the design inside damps from the hand gyro (its ``gyro_damping``)."""
        return self.inner.wants_gyro

    def gyro(self, gyro_hand: FloatArray, gyro_base: FloatArray | None = None) -> None:
        """One gyro sample for the design inside (:meth:`RobustController.gyro`)."""
        self.inner.gyro(gyro_hand, gyro_base)

    def update(self, t: float, frame: Frame | None) -> Command:
        """Read the socket, then one step of the design."""
        self._read(t)
        return self.inner.update(t, frame)

    def _bend(self, times: FloatArray) -> FloatArray:
        """The bend (n, 2) [rad] to hold at ``times`` (n,) [s]: the mode, then the clamp."""
        assert self._user is not None
        u = np.asarray(self._user(times)[0], dtype=float)
        if self.mode == "hand-level":
            g = predict_gravity(self._level_g, self._w, np.maximum(times - self._t, 0.0))
            tilts = [hand_tilt(ui, self._g0) for ui in u]
            u = np.array([level_bend(a, gi, ui) for a, gi, ui in zip(tilts, g, u, strict=True)])
        if self.clamp is not None:
            u = self.clamp.clamp(self.load.wrist, u)
        return u

    def reference(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The reference the design follows: u, u', u'' (n, 2) at ``t`` (n,) [s] (u' a
        difference of the bend over 1 ms, u'' 0); the first call of an MPC step logs the bend
        now."""
        assert self._user is not None
        times = np.atleast_1d(np.asarray(t, dtype=float))
        if self.mode == "relative" and self.clamp is None:
            return self._user(times)
        both = self._bend(np.concatenate([[self._t], times, times + _H]))
        n = times.size
        clamped = self.clamp.shortfall if self.clamp is not None else 0.0
        now = both[0]
        self.log.append((self._t, float(now[0]), float(now[1]), clamped > 0, clamped))
        u, u1 = both[1 : n + 1], both[n + 1 :]
        return u, (u1 - u) / _H, np.zeros_like(u)

    def report(self) -> GravityReport:
        """The logged references (:class:`GravityReport`)."""
        a = np.asarray(self.log, dtype=float).reshape(-1, 5)
        return GravityReport(t=a[:, 0], u_ref=a[:, 1:3], clamped=a[:, 3] > 0, shortfall=a[:, 4])
