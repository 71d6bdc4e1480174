"""Tendon commands to stepper-motor steps, the series-elastic tendon and a trapezoidal move.

Everything here is pure numpy: no I/O, no state: actuator physics, so it lives in the model
layer. The same functions drive the device emulator, the simulated rigs and the controllers'
tendon travel.

Conventions
-----------
* Motor position ``steps`` counts microsteps; positive steps reel the tendon in (shorten it).
* Tendon travel ``travel`` (m) is the length of tendon reeled in by the pulley,
  ``travel = steps * 2 pi r / (steps_per_rev * microsteps)``.
* ``length_change`` (m) is the travel that just takes up the slack at the current wrist
  configuration: the shortening ``l0 - l(q)`` of the tendon's routed path with respect to the
  straight wrist. The tendon is a linear spring in series with the pulley,
  ``T = k_t * max(travel - length_change, 0)``, and is slack (zero tension) otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from softwrist.errors import ConfigError

__all__ = [
    "StepperConfig",
    "TendonSpringConfig",
    "clip_steps",
    "move_duration",
    "step_towards",
    "steps_for_tension",
    "steps_from_travel",
    "tension_from_travel",
    "travel_for_tension",
    "travel_from_steps",
]

_EPS = 1e-9


def _check_positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0):
        raise ConfigError(f"{name} must be a finite number > 0, got {value!r}")


def _check_int_range(name: str, value: int, low: int, high: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ConfigError(f"{name} must be an integer in [{low}, {high}], got {value!r}")


@dataclass(frozen=True)
class StepperConfig:
    """One tendon actuator: a stepper motor with a pulley (all four motors share it).

    Parameters
    ----------
    pulley_radius_m : float
        Pulley (capstan) radius r in m, > 0.
    steps_per_rev : int
        Full steps per motor revolution (200 for a 1.8 degree motor), in [1, 100000].
    microsteps : int
        Driver microstepping factor, in [1, 256].
    max_speed_steps_s : float
        Speed limit in microsteps/s, > 0.
    max_accel_steps_s2 : float
        Acceleration limit in microsteps/s^2, > 0.
    min_position_steps, max_position_steps : int
        Soft position limits in microsteps (inclusive), int32, min < max.
    """

    pulley_radius_m: float = 0.008
    steps_per_rev: int = 200
    microsteps: int = 16
    max_speed_steps_s: float = 4000.0
    max_accel_steps_s2: float = 20000.0
    min_position_steps: int = -6400
    max_position_steps: int = 6400

    def __post_init__(self) -> None:
        _check_positive("pulley_radius_m", self.pulley_radius_m)
        _check_int_range("steps_per_rev", self.steps_per_rev, 1, 100_000)
        _check_int_range("microsteps", self.microsteps, 1, 256)
        _check_positive("max_speed_steps_s", self.max_speed_steps_s)
        _check_positive("max_accel_steps_s2", self.max_accel_steps_s2)
        _check_int_range("min_position_steps", self.min_position_steps, -(2**31), 2**31 - 2)
        _check_int_range(
            "max_position_steps", self.max_position_steps, self.min_position_steps + 1, 2**31 - 1
        )

    @property
    def steps_per_metre(self) -> float:
        """Microsteps per metre of tendon travel, ``steps_per_rev * microsteps / (2 pi r)``."""
        return self.steps_per_rev * self.microsteps / (2.0 * math.pi * self.pulley_radius_m)


@dataclass(frozen=True)
class TendonSpringConfig:
    """The series-elastic tendon.

    Parameters
    ----------
    k_t_n_per_m : float
        Tendon stiffness k_t in N/m, finite and > 0.
    """

    k_t_n_per_m: float = 2000.0

    def __post_init__(self) -> None:
        _check_positive("k_t_n_per_m", self.k_t_n_per_m)


def steps_from_travel(travel: ArrayLike, config: StepperConfig) -> NDArray[np.int64]:
    """Motor position for a tendon travel, rounded to the nearest microstep.

    ``steps = round(travel * steps_per_rev * microsteps / (2 pi r))``.

    Parameters
    ----------
    travel : array_like, shape (...)
        Tendon travel in m (positive reels the tendon in).
    config : StepperConfig
        The actuator.

    Returns
    -------
    numpy.ndarray of int64, shape (...)
        Motor positions in microsteps (not clipped; see :func:`clip_steps`).
    """
    return np.rint(np.asarray(travel, dtype=float) * config.steps_per_metre).astype(np.int64)


def travel_from_steps(steps: ArrayLike, config: StepperConfig) -> NDArray[np.float64]:
    """Tendon travel for a motor position, ``travel = steps * 2 pi r / (steps_per_rev * mu)``.

    ``mu`` is the microstepping factor.

    Parameters
    ----------
    steps : array_like, shape (...)
        Motor positions in microsteps (integers or real numbers).
    config : StepperConfig
        The actuator.

    Returns
    -------
    numpy.ndarray of float64, shape (...)
        Tendon travel in m.
    """
    return np.asarray(steps, dtype=float) / config.steps_per_metre


def clip_steps(steps: ArrayLike, config: StepperConfig) -> NDArray[np.int64]:
    """Clip motor positions to the soft limits ``[min_position_steps, max_position_steps]``.

    Parameters
    ----------
    steps : array_like, shape (...)
        Motor positions in microsteps.
    config : StepperConfig
        The actuator.

    Returns
    -------
    numpy.ndarray of int64, shape (...)
        The clipped positions in microsteps.
    """
    rounded = np.rint(np.asarray(steps, dtype=float))
    low, high = config.min_position_steps, config.max_position_steps
    return np.clip(rounded, low, high).astype(np.int64)


def tension_from_travel(
    travel: ArrayLike, length_change: ArrayLike, k_t: float
) -> NDArray[np.float64]:
    """Tension of the series-elastic tendon, ``T = k_t * max(travel - length_change, 0)``.

    Parameters
    ----------
    travel : array_like, shape (...)
        Tendon travel reeled in by the motor in m.
    length_change : array_like, shape (...)
        Travel that takes up the slack, the path shortening ``l0 - l(q)`` in m (broadcasts).
    k_t : float
        Tendon stiffness in N/m, > 0.

    Returns
    -------
    numpy.ndarray of float64, shape (...)
        Tension in N, zero when the tendon is slack.
    """
    _check_positive("k_t", k_t)
    stretch = np.asarray(travel, dtype=float) - np.asarray(length_change, dtype=float)
    return k_t * np.maximum(stretch, 0.0)


def tendon_travel(tension: ArrayLike, length_change: ArrayLike, k_t: float) -> NDArray[np.float64]:
    """The series-elastic tendon law inverted, ``travel = length_change + T / k_t``, unchecked.

    The one place the law is written; the controllers call it every step with their own
    tensions (a non-finite tension propagates, so a diverging run is caught by its state, not
    here). :func:`travel_for_tension` is the checked form for user input.

    Parameters
    ----------
    tension : array_like, shape (...)
        Tensions [N].
    length_change : array_like, shape (...)
        Tendon path shortening ``l0 - l(q)`` [m] (broadcasts).
    k_t : float
        Tendon stiffness [N/m].

    Returns
    -------
    numpy.ndarray of float64, shape (...)
        Tendon travel [m].
    """
    return np.asarray(length_change, dtype=float) + np.asarray(tension, dtype=float) / k_t


def travel_for_tension(
    tension: ArrayLike, length_change: ArrayLike, k_t: float
) -> NDArray[np.float64]:
    """Motor travel that produces a tension, ``travel = length_change + T / k_t``.

    The inverse of :func:`tension_from_travel` for ``T >= 0``; a zero tension returns the travel
    at which the tendon just becomes taut.

    Parameters
    ----------
    tension : array_like, shape (...)
        Desired tension in N, finite and >= 0.
    length_change : array_like, shape (...)
        Travel that takes up the slack in m (broadcasts).
    k_t : float
        Tendon stiffness in N/m, > 0.

    Returns
    -------
    numpy.ndarray of float64, shape (...)
        Tendon travel in m.

    Raises
    ------
    ConfigError
        If a tension is negative or not finite, or k_t is not > 0.
    """
    _check_positive("k_t", k_t)
    t = np.asarray(tension, dtype=float)
    if not np.all(np.isfinite(t)) or np.any(t < 0.0):
        raise ConfigError(f"tension must be finite and >= 0 N, got {t.tolist()!r}")
    return tendon_travel(t, length_change, k_t)


def steps_for_tension(
    tension: ArrayLike,
    length_change: ArrayLike,
    stepper: StepperConfig,
    spring: TendonSpringConfig,
) -> NDArray[np.int64]:
    """Motor positions that realise commanded tendon tensions, clipped to the position limits.

    ``steps = clip(round((length_change + T / k_t) * steps_per_metre))``.

    Parameters
    ----------
    tension : array_like, shape (...)
        Desired tensions in N, >= 0 (typically shape (4,)).
    length_change : array_like, shape (...)
        Travel that takes up the slack in m.
    stepper : StepperConfig
        The actuator.
    spring : TendonSpringConfig
        The tendon.

    Returns
    -------
    numpy.ndarray of int64, shape (...)
        Motor positions in microsteps.
    """
    travel = travel_for_tension(tension, length_change, spring.k_t_n_per_m)
    return clip_steps(travel * stepper.steps_per_metre, stepper)


def move_duration(distance: ArrayLike, max_speed: float, max_accel: float) -> NDArray[np.float64]:
    """Duration of a rest-to-rest time-optimal move with speed and acceleration limits.

    Trapezoidal if ``d >= V^2 / A``: ``t = d / V + V / A``; triangular otherwise:
    ``t = 2 sqrt(d / A)``.

    Parameters
    ----------
    distance : array_like, shape (...)
        Move length in steps (the sign is ignored).
    max_speed : float
        Speed limit V in steps/s, > 0.
    max_accel : float
        Acceleration limit A in steps/s^2, > 0.

    Returns
    -------
    numpy.ndarray of float64, shape (...)
        Move duration in s.
    """
    _check_positive("max_speed", max_speed)
    _check_positive("max_accel", max_accel)
    d = np.abs(np.asarray(distance, dtype=float))
    trapezoid = d / max_speed + max_speed / max_accel
    triangle = 2.0 * np.sqrt(d / max_accel)
    return np.where(d >= max_speed**2 / max_accel, trapezoid, triangle)


def _phase(
    d: NDArray[np.float64], w: NDArray[np.float64], vmax: float, amax: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Acceleration (towards the target), duration and "lands on target" of the current phase.

    ``d >= 0`` is the distance to go, ``w`` the velocity towards the target (both per motor).
    """
    brake_dist = np.where(w > 0.0, w * w / (2.0 * amax), 0.0)
    tol = _EPS * (1.0 + d)
    away = w < -_EPS
    braking = ~away & (w > _EPS) & (brake_dist >= d - tol)
    lands = braking & (brake_dist <= d + tol)
    over = ~away & ~braking & (w > vmax + _EPS)
    cruise = ~away & ~braking & ~over & (w >= vmax - _EPS)
    accel = ~away & ~braking & ~over & ~cruise & (d > tol)
    peak = np.minimum(np.sqrt(amax * d + 0.5 * w * w), vmax)
    acc = np.select([away | accel, braking | over], [amax, -amax], 0.0)
    dur = np.select(
        [away, braking, over, cruise, accel],
        [
            -w / amax,
            w / amax,
            (w - vmax) / amax,
            (d - brake_dist) / np.maximum(w, _EPS),
            (peak - w) / amax,
        ],
        np.inf,
    )
    return acc, np.maximum(dur, 0.0), lands


def step_towards(
    position: ArrayLike,
    velocity: ArrayLike,
    target: ArrayLike,
    dt: float,
    max_speed: float,
    max_accel: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Advance a time-optimal trapezoidal move towards ``target`` by ``dt`` (exact integration).

    Each motor follows bang-coast-bang motion with ``|v| <= V`` and ``|a| <= A`` that arrives at
    the target at rest; an initial velocity away from the target or above ``V`` is first
    removed at ``A``. Within ``dt`` the motion is integrated exactly phase by phase, so the
    result does not depend on how a time span is split into steps, and a rest-to-rest move ends
    exactly after :func:`move_duration`.

    Parameters
    ----------
    position, velocity, target : array_like, shape (n,) or ()
        Positions (steps), velocities (steps/s) and targets (steps) of n motors.
    dt : float
        Time step in s, >= 0.
    max_speed : float
        Speed limit V in steps/s, > 0.
    max_accel : float
        Acceleration limit A in steps/s^2, > 0.

    Returns
    -------
    position, velocity : numpy.ndarray of float64, shape (n,) or ()
        The state after ``dt``; a motor that arrives is snapped exactly to its target at rest.
    """
    _check_positive("max_speed", max_speed)
    _check_positive("max_accel", max_accel)
    if not (math.isfinite(dt) and dt >= 0.0):
        raise ConfigError(f"dt must be finite and >= 0 s, got {dt!r}")
    p, v, tgt = np.broadcast_arrays(
        *(np.asarray(x, dtype=float) for x in (position, velocity, target))
    )
    p, v, tgt = p.copy(), v.copy(), tgt.copy()
    left = np.full(p.shape, dt)
    for _ in range(8):
        err = tgt - p
        direction = np.where(err != 0.0, np.sign(err), np.where(v > 0.0, -1.0, 1.0))
        d, w = direction * err, direction * v
        done = (d <= _EPS * (1.0 + np.abs(tgt))) & (np.abs(w) <= _EPS)
        p, v = np.where(done, tgt, p), np.where(done, 0.0, v)
        left = np.where(done, 0.0, left)
        if not np.any(left > 0.0):
            break
        acc, dur, lands = _phase(d, w, max_speed, max_accel)
        tau = np.minimum(dur, left)
        p = p + direction * (w * tau + 0.5 * acc * tau * tau)
        v = direction * (w + acc * tau)
        finished = lands & (dur <= left)
        p, v = np.where(finished, tgt, p), np.where(finished, 0.0, v)
        left = left - tau
    return p, v
