"""The online reference shaper: jerk-limited moves to a live target, replanned when it changes.

A live source (a user, a ROS topic, a serial line) gives a target pose u* (2,) [rad] at any
instant and nothing of its future. :class:`TargetShaper` turns each new target into a
time-optimal jerk-limited trajectory from the state its current plan is in at that instant
(position, rate and acceleration continuous across the replan), computed with Ruckig (the
``shaper`` extra), and is itself a :class:`~softwrist.control.command.PathLike`: its values
after now are its plan, a known near future the designs preview like any path (the MPC's
horizon sees the shaper's own prediction; a design never sees a target before it is given).

The move is planned in the tendons' frame, w = R(-phi_1) u (phi_1 the first tendon's angle),
with per-axis bounds on |w'|, |w''|, |w'''| (:class:`ShaperLimits`). On the four tendons at 90
degree spacing each axis is one antagonist pair, so the bounds are exactly the bounds on each
motor (:func:`shaper_limits` derives them from the steppers' speed and acceleration limits,
the moment arm, the series-elastic stretch and the tendon limit, ``docs/shaper.md``).

A target first passes the optional ``clamp`` (a hook for the holdable set, e.g.
:meth:`~softwrist.control.holdable_clamp.HoldableClamp.clamp`), then the bending limit
|u*| <= ``bend_max``; a plan from rest to a target inside the disc is a straight segment, so it
stays inside; a replan from a moving state can bow past it, so the planned pose is projected
back radially onto the disc (its rate and acceleration set to 0 there).

The shaper keeps its newest ``keep`` plans (:data:`HISTORY` by default), not every plan of the
run: its memory is bounded however long a live session goes on. It answers for any time from
the start of the oldest plan it holds (before the first target: the start pose); an earlier
time, once a plan was let go, is a ConfigError (``docs/live.md``, "Bounded memory").
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from softwrist.errors import ConfigError
from softwrist.model.actuation import StepperConfig, TendonSpringConfig
from softwrist.model.dynamics import dynamics_terms
from softwrist.model.params import WristParams

__all__ = [
    "DEFAULT_BRAKING",
    "DEFAULT_JERK_TIME",
    "DEFAULT_MARGIN",
    "HISTORY",
    "SHAPER_BEND_MAX",
    "ShaperLimits",
    "TargetShaper",
    "first_motion_time",
    "motor_minimum_time",
    "shaper_limits",
]

FloatArray = NDArray[np.float64]
Clamp = Callable[[FloatArray], FloatArray]
#: The bending limit of the shaped reference [rad] (45 degrees, the live sources' limit).
SHAPER_BEND_MAX = math.radians(45.0)
#: Fraction of the motors' speed and of the tension headroom the plan uses: the rest is the
#: feedback's (disturbances, the hand's inertia stretching the tendons). A move starts at the
#: motors' full acceleration (the steppers' own profile enforces it anyway).
DEFAULT_MARGIN = 0.8
#: Fraction of the acceleration bound a move brakes with: braking at the motors' full
#: acceleration rings the hand's mode on its tendons past the target (docs/shaper.md).
DEFAULT_BRAKING = 0.4
#: Time the acceleration takes to build up to its bound [s] (jerk = acceleration / this).
DEFAULT_JERK_TIME = 0.05
#: Plans the shaper keeps (and segments a live path keeps): its memory bound.
HISTORY = 1024


@dataclass(frozen=True)
class ShaperLimits:
    """Per-axis bounds of the shaped reference in the tendons' frame.

    Attributes
    ----------
    velocity, acceleration, jerk : float
        Bounds on |w'| [rad/s], |w''| [rad/s^2] and |w'''| [rad/s^3] on each axis.
    bend_max : float
        Largest |u| [rad] of a target and of the plan.
    frame : float
        Angle of the first planning axis from ux [rad] (the first tendon's angle).
    braking : float or None
        Bound on the deceleration towards the target on each axis [rad/s^2] (None: the
        acceleration bound): a move may start harder than it stops.
    """

    velocity: float
    acceleration: float
    jerk: float
    bend_max: float = SHAPER_BEND_MAX
    frame: float = 0.0
    braking: float | None = None

    def __post_init__(self) -> None:
        if self.braking is None:
            object.__setattr__(self, "braking", self.acceleration)
        for name in ("velocity", "acceleration", "jerk", "braking"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"shaper {name} = {value!r} must be a finite number > 0")
        if not 0.0 < self.bend_max < math.pi:
            raise ConfigError(f"shaper bend_max = {self.bend_max!r} rad must be in (0, pi)")


def _frame(model: WristParams) -> tuple[float, float]:
    """The planning frame's angle [rad] (the first tendon's) and the spread: a per-axis bound
    b gives a tendon at angle phi from it at most (|cos phi| + |sin phi|) b (1 on four tendons
    at 90 degrees)."""
    angles = np.asarray(model.tendons.angles, dtype=float)
    rel = angles - angles[0]
    return float(angles[0]), float(np.max(np.abs(np.cos(rel)) + np.abs(np.sin(rel))))


def _travel_gain(model: WristParams, spring: TendonSpringConfig) -> tuple[float, float]:
    """(kb [N m/rad], g [m/rad]): the bending stiffness the tendons hold (with the hand's
    weight when gravity is on) and the motor travel per radian at rest, g = r + kb / (r k_t)."""
    r = model.tendons.radius
    kb = model.stiffness
    if model.gravity_on and model.payload is not None:
        kb += (
            float(np.linalg.norm(model.gravity))
            * model.payload.mass
            * (model.length + model.payload.com_offset)
        )
    return kb, r + kb / (r * spring.k_t_n_per_m)


def _motor_limits(stepper: StepperConfig) -> tuple[float, float]:
    """The motors' speed [m/s] and acceleration [m/s^2] limits in tendon travel."""
    per_m = stepper.steps_per_metre
    return stepper.max_speed_steps_s / per_m, stepper.max_accel_steps_s2 / per_m


def motor_minimum_time(
    model: WristParams,
    stepper: StepperConfig,
    spring: TendonSpringConfig,
    displacement: ArrayLike,
    fraction: float,
) -> float:
    """The least time [s] in which the motors' limits bring a move of ``displacement`` (2,)
    [rad] from rest to ``fraction`` of the way (``docs/shaper.md``, "The motors' minimum").

    Each motor runs its own trapezoid (speed v_m, acceleration a_m, no jerk bound) over the
    travel g |w_i| of its axis; the move is there when the longer axis is: the trapezoid of
    v_m / g, a_m / g over D = max |w_i| reaches s = fraction D at
    sqrt(2 s / a) (accelerating), t_1 + (s - d_1) / v_p (cruising) or T - sqrt(2 (D - s) / a)
    (braking), with v_p = min(v, sqrt(a D)), t_1 = v_p / a, d_1 = v_p^2 / (2 a).
    """
    if not 0.0 <= fraction <= 1.0:
        raise ConfigError(f"fraction = {fraction!r} must be in [0, 1]")
    frame, spread = _frame(model)
    c, s_ = math.cos(frame), math.sin(frame)
    d = np.asarray(displacement, dtype=float).reshape(2)
    w = np.array([c * d[0] + s_ * d[1], -s_ * d[0] + c * d[1]])
    D = float(np.max(np.abs(w))) * spread
    _, gain = _travel_gain(model, spring)
    v_m, a_m = _motor_limits(stepper)
    v, a = v_m / gain, a_m / gain
    vp = min(v, math.sqrt(a * D))
    if vp == 0.0:
        return 0.0
    t1, d1 = vp / a, vp * vp / (2.0 * a)
    total = 2.0 * t1 + (D - 2.0 * d1) / vp
    s = fraction * D
    if s <= d1:
        return math.sqrt(2.0 * s / a)
    if s <= D - d1:
        return t1 + (s - d1) / vp
    return total - math.sqrt(max(2.0 * (D - s) / a, 0.0))


def first_motion_time(
    model: WristParams,
    stepper: StepperConfig,
    spring: TendonSpringConfig,
    displacement: ArrayLike,
    fraction: float = 0.1,
) -> float:
    """The least time [s] in which the motors' limits move the wrist, hand and all, from rest
    through ``fraction`` of ``displacement`` (2,) [rad] (``docs/shaper.md``, "The motors'
    minimum"); NaN beyond half the mode's period, where this bound no longer holds.

    Along an axis the wrist is the inertia M (at zero bend) on its antagonist pair: the
    agonist's motor reels in x_1, the antagonist's pays out x_2, and with both tendons taut
    M w'' = r k_t (x_1 + x_2) - (2 r^2 k_t + kb) w, a mode of omega^2 = (2 r^2 k_t + kb) / M.
    Letting the antagonist's tension go below zero (it cannot: it goes slack) only adds
    authority, so this model's least time is a lower bound. Its impulse response is >= 0 up to
    pi / omega, and a motor from rest is nowhere ahead of its full acceleration a_m, so until
    then no move is ahead of w(t) = (2 a_m r k_t / (2 r^2 k_t + kb)) (t^2 / 2 - (1 - cos omega
    t) / omega^2), solved here for w = fraction D (D the longer axis's share).
    """
    if not 0.0 < fraction <= 1.0:
        raise ConfigError(f"fraction = {fraction!r} must be in (0, 1]")
    frame, spread = _frame(model)
    c, s_ = math.cos(frame), math.sin(frame)
    d = np.asarray(displacement, dtype=float).reshape(2)
    D = max(abs(c * d[0] + s_ * d[1]), abs(-s_ * d[0] + c * d[1])) * spread
    kb, _ = _travel_gain(model, spring)
    r, k = model.tendons.radius, spring.k_t_n_per_m
    _, a_m = _motor_limits(stepper)
    M = float(dynamics_terms(np.array([1e-3, 0.0]), np.zeros(2), model).M[0, 0])
    spring_rate = 2.0 * r * r * k + kb
    omega = math.sqrt(spring_rate / M)
    gain = spring_rate / (2.0 * r * k)  # [m of the pair's mean travel / rad]
    t_half = math.pi / omega
    t_speed = _motor_limits(stepper)[0] / a_m

    def reach(t: float) -> float:
        return a_m / gain * (0.5 * t * t - (1.0 - math.cos(omega * t)) / omega**2)

    end = min(t_half, t_speed)
    goal = fraction * D
    if reach(end) < goal:
        return math.nan
    lo, hi = 0.0, end
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if reach(mid) < goal else (lo, mid)
    return 0.5 * (lo + hi)


def shaper_limits(
    model: WristParams,
    stepper: StepperConfig,
    spring: TendonSpringConfig,
    bend_max: float = SHAPER_BEND_MAX,
    margin: float = DEFAULT_MARGIN,
    jerk_time: float = DEFAULT_JERK_TIME,
    braking: float = DEFAULT_BRAKING,
) -> ShaperLimits:
    """The shaper's bounds from the actuators (``docs/shaper.md``, "Bounds").

    A motor's travel is the tendon's shortening plus its stretch, x = r w + F / k_t, with the
    tension F = (kb w + M w'') / r of the pair that bends the wrist along its axis, so at rest
    a radian of bend costs g = r + kb / (r k_t) metres of travel. The motors' speed v_m and
    acceleration a_m [m/s, m/s^2] bound w' by v_m / g and w'' by a_m / g; the tendon limit
    bounds w'' at the bending limit by (r (F_max - F_pre) - kb bend_max) / M (F_pre the
    tension_min floor of 1 N, M the largest inertia on the way). The speed and the tension
    bound take ``margin``, braking ``braking`` of the acceleration bound; jerk = acceleration
    / ``jerk_time``.

    Parameters
    ----------
    model : WristParams
        The wrist (its tendon radius, angles and limits, stiffness, hand).
    stepper : StepperConfig
        The motors' limits and pulley.
    spring : TendonSpringConfig
        The series-elastic tendons.
    bend_max : float
        Bending limit [rad].
    margin : float
        Fraction in (0, 1] of the motors' speed and of the tension headroom used.
    jerk_time : float
        Build-up time of the acceleration [s], > 0.
    braking : float
        Fraction in (0, 1] of the acceleration bound used to brake.

    Returns
    -------
    ShaperLimits
    """
    if not 0.0 < margin <= 1.0:
        raise ConfigError(f"shaper margin = {margin!r} must be in (0, 1]")
    if not 0.0 < braking <= 1.0:
        raise ConfigError(f"shaper braking = {braking!r} must be in (0, 1]")
    if not (math.isfinite(jerk_time) and jerk_time > 0):
        raise ConfigError(f"shaper jerk_time = {jerk_time!r} s must be > 0")
    t = model.tendons
    r = t.radius
    frame, spread = _frame(model)
    kb, gain = _travel_gain(model, spring)
    v_m, a_m = _motor_limits(stepper)
    inertia = max(
        float(np.linalg.eigvalsh(dynamics_terms(np.array([a, 0.0]), np.zeros(2), model).M)[-1])
        for a in np.linspace(1e-3, bend_max, 5)
    )
    pre = max(t.tension_min, 1.0)
    headroom = r * (t.tension_max - pre) - kb * bend_max
    if headroom <= 0:
        raise ConfigError(
            f"the tendons cannot hold bend_max = {math.degrees(bend_max):.1f} deg "
            f"(tension_max {t.tension_max:g} N at radius {r:g} m)"
        )
    acc = min(a_m / gain, margin * headroom / inertia) / spread
    return ShaperLimits(
        velocity=margin * v_m / gain / spread,
        acceleration=acc,
        jerk=acc / jerk_time,
        braking=braking * acc,
        bend_max=bend_max,
        frame=frame,
    )


def _ruckig() -> object:
    try:
        import ruckig
    except ImportError:  # pragma: no cover - the extra is part of the test set
        raise ConfigError(
            "the target shaper needs Ruckig: pip install 'softwrist[shaper]'"
        ) from None
    return ruckig


class TargetShaper:
    """Jerk-limited reference to a live target (module docstring).

    Parameters
    ----------
    limits : ShaperLimits
        The bounds.
    start : array_like, shape (2,)
        Pose at rest before the first target [rad].
    clamp : callable, optional
        u* (2,) -> the pose (2,) [rad] the reference may go to (the holdable set's hook).
    keep : int
        Plans kept, >= 2: the newest ``keep`` (module docstring).
    """

    def __init__(
        self,
        limits: ShaperLimits,
        start: ArrayLike = (0.0, 0.0),
        clamp: Clamp | None = None,
        keep: int = HISTORY,
    ) -> None:
        if not (isinstance(keep, int) and keep >= 2):
            raise ConfigError(f"shaper keep = {keep!r} plans must be an integer >= 2")
        self.keep = keep
        self.limits = limits
        self.start = self._disc(np.asarray(start, dtype=float).reshape(2))
        self.clamp = clamp
        c, s = math.cos(limits.frame), math.sin(limits.frame)
        self._R = np.array([[c, s], [-s, c]])  # u -> w
        rk = _ruckig()
        self._rk = rk
        self._otg = rk.Ruckig(2)  # type: ignore[attr-defined]
        self.reset()

    def _disc(self, u: FloatArray) -> FloatArray:
        a = math.hypot(float(u[0]), float(u[1]))
        b = self.limits.bend_max
        return u * (b / a) if a > b else u.copy()

    def reset(self) -> None:
        """Back at rest at the start pose, no target."""
        self._t0: list[float] = []
        self._plans: list[object] = []
        self._frames: list[FloatArray] = []  # u -> the plan's coordinates
        self._dropped = False  # plans before the oldest held were let go
        self.target = self.start.copy()

    @property
    def held(self) -> int:
        """Plans held now (at most :attr:`keep`)."""
        return len(self._plans)

    def command(
        self,
        t: float,
        target: ArrayLike,
        state: tuple[ArrayLike, ArrayLike, ArrayLike] | None = None,
    ) -> None:
        """A new target u* (2,) [rad] from time ``t`` [s] on (not before the last one): the
        plan restarts from its own state at ``t`` towards the (clamped) target, or from
        ``state`` (u, u', u''), each (2,) [rad, rad/s, rad/s^2]: where a path that was not
        this plan until ``t`` (a live path integrating velocity commands) hands over."""
        goal = np.asarray(target, dtype=float).reshape(2)
        if not np.all(np.isfinite(goal)):
            raise ConfigError(f"target = {goal.tolist()!r} must be finite (rad)")
        if self._t0 and t < self._t0[-1]:
            raise ConfigError(f"target at t = {t!r} s before the last one at {self._t0[-1]!r} s")
        if self.clamp is not None:
            goal = np.asarray(self.clamp(goal), dtype=float).reshape(2)
        goal = self._disc(goal)
        if state is None:
            u, ud, udd = self._state(float(t))
        else:
            u, ud, udd = (np.asarray(x, dtype=float).reshape(2) for x in state)
            u = self._disc(u)
        rk, lim = self._rk, self.limits
        # each axis is planned in the direction it moves, so that the acceleration bound
        # starts the move and the braking bound ends it
        sign = np.where(self._R @ (goal - u) < 0.0, -1.0, 1.0)
        R = sign[:, None] * self._R
        inp = rk.InputParameter(2)  # type: ignore[attr-defined]
        inp.current_position = (R @ u).tolist()
        inp.current_velocity = (R @ ud).tolist()
        inp.current_acceleration = (R @ udd).tolist()
        inp.target_position = (R @ goal).tolist()
        inp.target_velocity = [0.0, 0.0]
        inp.target_acceleration = [0.0, 0.0]
        inp.max_velocity = [lim.velocity] * 2
        inp.max_acceleration = [lim.acceleration] * 2
        inp.min_acceleration = [-float(lim.braking or lim.acceleration)] * 2
        inp.max_jerk = [lim.jerk] * 2
        inp.synchronization = rk.Synchronization.Phase  # type: ignore[attr-defined]
        plan = rk.Trajectory(2)  # type: ignore[attr-defined]
        result = self._otg.calculate(inp, plan)
        if result not in (rk.Result.Working, rk.Result.Finished):  # type: ignore[attr-defined]
            raise ConfigError(f"the shaper found no trajectory to {goal.tolist()!r} ({result})")
        if self._t0 and t == self._t0[-1]:
            self._plans[-1], self._frames[-1] = plan, R
        else:
            self._t0.append(float(t))
            self._plans.append(plan)
            self._frames.append(R)
            if len(self._plans) > self.keep:
                del self._t0[0], self._plans[0], self._frames[0]
                self._dropped = True
        self.target = goal

    def forget(self, before: float) -> None:
        """Let go of the plans no longer in force at or after ``before`` [s] (the plan in force
        at ``before`` stays): a live path drops its own history with this."""
        while len(self._t0) > 1 and self._t0[1] <= before:
            del self._t0[0], self._plans[0], self._frames[0]
            self._dropped = True

    @property
    def duration(self) -> float:
        """Time [s] the plan in force takes from its start (0 with no target)."""
        return float(self._plans[-1].duration) if self._plans else 0.0  # type: ignore[attr-defined]

    @property
    def arrival(self) -> float:
        """When the plan in force reaches its target [s] (0 with no target)."""
        return self._t0[-1] + self.duration if self._t0 else 0.0

    def _plan_state(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The unclamped (u, u', u'') of the plans at time ``t``, each (2,)."""
        if not self._t0 or t < self._t0[0]:
            if self._dropped:
                raise ConfigError(
                    f"t = {t!r} s is before the shaper's oldest plan held, at "
                    f"{self._t0[0]!r} s (it keeps its last {self.keep})"
                )
            return self.start.copy(), np.zeros(2), np.zeros(2)
        i = bisect.bisect_right(self._t0, t) - 1
        plan = self._plans[i]
        tau = min(t - self._t0[i], float(plan.duration))  # type: ignore[attr-defined]
        p, v, a = plan.at_time(tau)  # type: ignore[attr-defined]
        R = self._frames[i]
        return R.T @ np.asarray(p), R.T @ np.asarray(v), R.T @ np.asarray(a)

    def _state(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        u, ud, udd = self._plan_state(t)
        a = math.hypot(float(u[0]), float(u[1]))
        if a > self.limits.bend_max:
            return u * (self.limits.bend_max / a), np.zeros(2), np.zeros(2)
        return u, ud, udd

    def __call__(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """u [rad], u' [rad/s], u'' [rad/s^2] (n, 2) at the times ``t`` (n,) [s]: the past
        moves and, after now, the plan in force (module docstring)."""
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.zeros((3, tt.size, 2))
        for k, tk in enumerate(tt):
            out[0, k], out[1, k], out[2, k] = self._state(float(tk))
        return out[0], out[1], out[2]
