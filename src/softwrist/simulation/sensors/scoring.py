"""Scoring proprioception on a recorded run: the estimator and its two baselines fed the same
sensor streams, their (alpha, gamma) against the plant's truth (docs/estimation.md).

Every method sees the block means of the IMU samples (``block`` samples each, 100 Hz at the
default 1 kHz and 10) and the step counts at each block's end, and is scored there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from softwrist.control.paths import CirclePath, LinePath
from softwrist.control.proprioception import (
    EstimateTrack,
    ProprioceptionNoise,
    ProprioceptiveEstimator,
    quasi_static_bending,
)
from softwrist.control.proprioception_baselines import MahonyPair
from softwrist.control.reference import Reference
from softwrist.errors import ConfigError
from softwrist.model.forearm import ForearmMotion, forearm_motion, rest_orientation
from softwrist.model.holdable import oriented
from softwrist.model.kinematics import arc_from_curvature, wrap_angle
from softwrist.model.params import WristParams
from softwrist.simulation.sensors.config import SensorSet
from softwrist.simulation.sensors.run import SensorRun, sensor_run

__all__ = [
    "FOREARMS",
    "METHODS",
    "SCENARIOS",
    "WALKING_DAMPING",
    "EstimationScore",
    "estimate_all",
    "nees",
    "scenario_model",
    "scenario_run",
    "score",
    "walking_forearm",
]

FloatArray = NDArray[np.float64]
#: The methods scored: the estimator, the Mahony pair, the step-count inverse.
METHODS = ("estimator", "mahony", "steps")
#: Bending above which gamma is scored [rad] (the issue's 0.2 rad).
GAMMA_FROM = 0.2
#: The scored motions: the paper's 35 degree move (gamma = 0, from t = 2 s over 1 s), a circle
#: (25 degrees at 0.5 Hz) and a hold (the move, then the pose held to the end). The move and the
#: circle are made walking (:data:`WALKING`); the hold is on a still forearm.
SCENARIOS = ("move", "circle", "hold")
#: The scenarios that walk.
WALKING = ("move", "circle")
#: The forearm of the scenarios is pitched 45 degrees up, where the 35 degree move with the hand
#: is holdable, in either convention: its turn from palm down (model.forearm) for each. Palm
#: up, gravity pulls the hand towards extension; palm down, towards flexion (the mirror image
#: across the bending plane); in both, part of it is along the forearm.
FOREARM_PITCH = math.radians(45.0)
FOREARMS = {"palm up": math.pi, "palm down": 0.0}
#: The damping ratio of the wrist on a walking forearm: the stand-in for a controlled wrist
#: (issue 22 scores the estimator with the default design holding the wrist, and the controller
#: damps what the hand's gyro sees). The open-loop wrist with the hand and the object, at the
#: default 0.1, resonates near the walking frequency and swings tens of degrees at several rad/s,
#: a motion a controlled wrist does not make; 0.7 is a well-damped closed loop.
WALKING_DAMPING = 0.7
#: The held object [kg], picked up at t = 0.5 s.
HELD_MASS, HELD_FROM = 0.2, 0.5


@dataclass(frozen=True)
class EstimationScore:
    """Errors of one method on one run.

    Attributes
    ----------
    alpha_rms, alpha_max : float
        RMS and largest |alpha_hat - alpha| [rad].
    gamma_rms : float
        RMS of the wrapped gamma error where alpha > 0.2 rad [rad] (nan if never).
    final : float
        |u_hat - u| at the last estimate [rad].
    """

    alpha_rms: float
    alpha_max: float
    gamma_rms: float
    final: float


def score(u_hat: FloatArray, u: FloatArray) -> EstimationScore:
    """Score estimates ``u_hat`` (n, 2) against the truth ``u`` (n, 2) [rad]."""
    a_hat, g_hat = arc_from_curvature(u_hat[:, 0], u_hat[:, 1])
    a, g = arc_from_curvature(u[:, 0], u[:, 1])
    ea = np.asarray(a_hat - a, dtype=float)
    big = np.asarray(a, dtype=float) > GAMMA_FROM
    eg = np.asarray(wrap_angle(np.asarray(g_hat - g)), dtype=float)[big]
    return EstimationScore(
        alpha_rms=float(np.sqrt(np.mean(ea**2))),
        alpha_max=float(np.max(np.abs(ea))),
        gamma_rms=float(np.sqrt(np.mean(eg**2))) if eg.size else float("nan"),
        final=float(np.hypot(*(u_hat[-1] - u[-1]))),
    )


def nees(track: EstimateTrack, u: FloatArray) -> FloatArray:
    """The normalised estimation error squared of the filter's u, (n,): ``e^T P_u^-1 e`` with
    e the error against the truth ``u`` (n, 2) [rad] and P_u the track's covariance; chi-square
    with 2 degrees of freedom (mean 2) for a consistent filter."""
    e = track.u - u
    return np.asarray(np.einsum("ni,nij,nj->n", e, np.linalg.inv(track.u_cov), e), dtype=float)


def estimate_all(
    run: SensorRun,
    model: WristParams,
    block: int = 10,
    noise: ProprioceptionNoise | None = None,
) -> tuple[NDArray[np.int64], dict[str, FloatArray], EstimateTrack]:
    """Each method's bending estimate (nb, 2) [rad] on ``run`` at the sample indices (nb,), and
    the estimator's whole track (its held mass and twist too).

    ``model`` is the wrist as the controller knows it (no held object, its gravity the fixed
    forearm's, which the step-count inverse uses; the estimator measures it).
    """
    dt = float(run.t[1] - run.t[0])
    est = ProprioceptiveEstimator(model, run.steps_per_metre, run.k_t, dt, block, noise)
    track = est.run(run.hand_gyro, run.hand_accel, run.base_gyro, run.base_accel, run.steps)
    nb = track.index.size
    means = [
        a[: nb * block].reshape(nb, block, 3).mean(axis=1)
        for a in (run.hand_gyro, run.hand_accel, run.base_gyro, run.base_accel)
    ]
    mahony = MahonyPair()
    u_m = np.array(
        [mahony.step(means[0][i], means[1][i], means[2][i], means[3][i], block * dt)
         for i in range(nb)]
    )  # fmt: skip
    u_s = np.empty((nb, 2))
    guess = np.zeros(2)
    last = None
    for i, k in enumerate(track.index):
        if last is None or np.any(run.steps[k] != last):  # a static inverse of unchanged steps
            guess = quasi_static_bending(
                model, run.steps[k], run.steps_per_metre, run.k_t, u0=guess
            )
            last = run.steps[k]
        u_s[i] = guess
    return track.index, {"estimator": track.u, "mahony": u_m, "steps": u_s}, track


def _roll(palm: str) -> float:
    if palm not in FOREARMS:
        raise ConfigError(f"forearm convention {palm!r} is unknown; allowed {', '.join(FOREARMS)}")
    return FOREARMS[palm]


def scenario_model(
    base: WristParams, palm: str = "palm up", damping_ratio: float = 0.1
) -> WristParams:
    """The scenarios' wrist as the controller knows it: ``base`` (with its hand) on the still
    forearm of :data:`FOREARM_PITCH` and ``palm`` (a key of :data:`FOREARMS`), with a
    structural ``damping_ratio`` (default 0.1: an open-loop run of an undamped wrist rings for
    ever)."""
    if base.payload is None:
        raise ConfigError("the estimation scenarios need the wrist's hand (wrist.payload)")
    return oriented(replace(base, damping_ratio=damping_ratio), FOREARM_PITCH, _roll(palm))


def walking_forearm(palm: str = "palm up") -> ForearmMotion:
    """The scenarios' forearm walking: the library's walking accelerations (0.4 g vertical at
    1.9 Hz, :func:`~softwrist.model.forearm.forearm_motion`) on the forearm of
    :func:`scenario_model`."""
    walk = forearm_motion("walking")
    rest = rest_orientation(FOREARM_PITCH, _roll(palm))
    return replace(walk, name=f"walking, {palm}", rest=rest)


def scenario_run(
    name: str,
    model: WristParams,
    duration: float,
    sensors: SensorSet | None = None,
    palm: str = "palm up",
    walking: bool | None = None,
) -> SensorRun:
    """Record scenario ``name`` (one of :data:`SCENARIOS`) of ``duration`` [s] on ``model``
    (:func:`scenario_model` of the same ``palm``), the object of :data:`HELD_MASS` picked up at
    :data:`HELD_FROM`; the forearm walks (:func:`walking_forearm`) if ``walking`` (None: for
    the scenarios of :data:`WALKING`)."""
    move = LinePath(Reference(kind="quintic", start=0.0, target=math.radians(35.0), t0=2.0,
                              duration=1.0), gamma=0.0)  # fmt: skip
    if name == "move" or name == "hold":
        path: LinePath | CirclePath = move
    elif name == "circle":
        path = CirclePath(amplitude=math.radians(25.0), frequency=0.5, move_time=1.3)
    else:
        raise ConfigError(f"scenario {name!r} is unknown; allowed {', '.join(SCENARIOS)}")
    walks = name in WALKING if walking is None else walking
    if walks and name == "hold":
        raise ConfigError("the hold is on a still forearm (walking=False)")
    return sensor_run(
        model, path, duration, sensors or SensorSet(seed=1), held_mass=HELD_MASS,
        held_from=HELD_FROM, static_from=3.0 if name == "hold" else None,
        forearm=walking_forearm(palm) if walks else None,
    )  # fmt: skip
