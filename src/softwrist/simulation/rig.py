"""The realistic plant's periphery: stepper-driven series-elastic tendons and a camera.

Actuation (``ActuationSettings``):

* ``"tension"``: an ideal tension source; the commanded tensions act as they are, held
  (zero-order) over the controller's inner period;
* ``"stepper"``: as on the rig. The controller commands a tendon travel x_i [m] per motor; the
  motor position is quantised to whole microsteps, moves towards its target with the speed and
  acceleration limits of a trapezoidal profile (:func:`~softwrist.model.actuation.step_towards`)
  and pulls a linear series-elastic tendon, whose tension is

      T_i = k_t max(x_i - s_i, 0),     s_i the plant's own tendon shortening,

  so a tendon goes slack when its travel is short (the plant applies the law:
  :class:`~softwrist.simulation.plant.Drive`).

Measurement (``SensorSettings`` of :mod:`softwrist.simulation.scenarios`): the camera samples the
true curvature (ux, uy) at ``rate_hz``, adds white noise of ``noise_std`` [rad] to each
component, drops a frame with probability ``dropout`` and delivers it ``latency_s`` later.

:func:`rig_preset` is the rig: steppers, 2000 N/m tendons, a 30 Hz camera with 33 ms latency,
1 mrad noise and 2 % dropped frames.

Feedback (``RigSettings.feedback``): ``"camera"`` feeds the controller the camera's frames (or
the exact bending where the rig has no camera); ``"imu"`` feeds it the proprioceptive estimate of
the onboard IMUs and the motor step counts instead
(:class:`~softwrist.simulation.sensors.imu_feed.ImuFeedback`, docs/imu-feedback.md), the camera
still exposed and logged as ground truth but never read by the controller.
:func:`feedback_sensor` is what the design is matched to for either source.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from softwrist.control.command import Frame
from softwrist.control.health import CAMERA_NOISE_SIGMA
from softwrist.errors import ConfigError
from softwrist.model.actuation import StepperConfig, TendonSpringConfig
from softwrist.model.params import check_range
from softwrist.simulation.plant import Drive
from softwrist.simulation.scenarios import SensorSettings

__all__ = [
    "CAMERA_LATENCY_S",
    "CAMERA_NOISE_STD",
    "FEEDBACKS",
    "IMU_BLOCK",
    "ActuationSettings",
    "Camera",
    "RigSettings",
    "StepperBank",
    "default_rig",
    "feedback_sensor",
    "ideal_preset",
    "rig_preset",
]

FloatArray = NDArray[np.float64]
#: Noise of the rig's camera on each bending component [rad] (about the tracker's alpha p95 on
#: webcam-like 640x480 frames, ``docs/tracking.md``), and what a design built without a rig
#: assumes (the paper design's frame gate assumes it too: ``control.health``).
CAMERA_NOISE_STD = CAMERA_NOISE_SIGMA
#: The rig camera's latency, exposure to frame at the controller [s].
CAMERA_LATENCY_S = 0.033
ActuationMode = Literal["tension", "stepper"]
#: The measurement sources of the rig loop (module docstring).
FEEDBACKS = ("camera", "imu")
#: IMU samples per step of the proprioceptive estimator: at the 1 kHz ODR an estimate every
#: 10 ms (:class:`~softwrist.control.proprioception.ProprioceptiveEstimator`'s default block).
IMU_BLOCK = 10


@dataclass(frozen=True)
class ActuationSettings:
    """How the tendons are driven (module docstring).

    Attributes
    ----------
    mode : {"tension", "stepper"}
        Ideal tension source or stepper + series-elastic tendon.
    stepper : StepperConfig
        Motor, pulley, microstepping, speed and acceleration limits.
    spring : TendonSpringConfig
        Series-elastic tendon stiffness k_t [N/m] of the real tendons.
    """

    mode: ActuationMode = "tension"
    stepper: StepperConfig = field(default_factory=StepperConfig)
    spring: TendonSpringConfig = field(default_factory=TendonSpringConfig)

    def __post_init__(self) -> None:
        if self.mode not in ("tension", "stepper"):
            raise ConfigError(f"actuation.mode = {self.mode!r}; allowed 'tension', 'stepper'")


@dataclass(frozen=True)
class RigSettings:
    """Actuation and measurement of a simulated run, and the integration step.

    Attributes
    ----------
    actuation : ActuationSettings
        Tendon actuation.
    sensor : SensorSettings
        Camera (rate None: exact, continuous state feedback).
    dt : float
        Fixed step of the plant integrator (classical RK4) [s].
    name : str
        Name of the preset.
    feedback : {"camera", "imu"}
        What the controller is fed (module docstring).
    """

    actuation: ActuationSettings = field(default_factory=ActuationSettings)
    sensor: SensorSettings = field(default_factory=SensorSettings)
    dt: float = 5e-4
    name: str = "ideal"
    feedback: str = "camera"

    def __post_init__(self) -> None:
        check_range("rig.dt", self.dt, 0.0, 0.01, low_open=True, unit="s")
        if self.feedback not in FEEDBACKS:
            raise ConfigError(
                f"rig.feedback = {self.feedback!r}; allowed {', '.join(map(repr, FEEDBACKS))}"
            )


def feedback_sensor(rig: RigSettings, odr_hz: float = 1000.0) -> SensorSettings:
    """The measurement a design on ``rig`` is matched to: the camera's (``rig.sensor``), or for
    ``feedback = "imu"`` the proprioceptive estimate's, every ``IMU_BLOCK`` samples of the IMUs'
    ``odr_hz`` [Hz] (100 Hz at 1 kHz). Its latency is zero: the estimate of a block holds at
    the block's last sample (the rotation is integrated up to it) and is handed over at that
    sample's controller step. Its nominal noise is the camera's: each frame carries the
    estimator's own covariance, which weights the observer's gain
    (:attr:`~softwrist.control.command.Frame.cov`), so the nominal only sets the steady-state
    prior the weighting starts from."""
    if rig.feedback == "camera":
        return rig.sensor
    return SensorSettings(rate_hz=odr_hz / IMU_BLOCK, noise_std=CAMERA_NOISE_STD)


def rig_preset(seed: int = 0) -> RigSettings:
    """The rig: steppers on 2000 N/m tendons, camera 30 Hz, 33 ms, 1 mrad, 2 % dropped frames."""
    sensor = SensorSettings(
        rate_hz=30.0, latency_s=CAMERA_LATENCY_S, noise_std=CAMERA_NOISE_STD, dropout=0.02,
        seed=seed,
    )  # fmt: skip
    return RigSettings(ActuationSettings(mode="stepper"), sensor, name="rig")


def ideal_preset() -> RigSettings:
    """Ideal tension source and exact continuous measurement (the paper's simulation)."""
    return RigSettings()


def default_rig(rate_hz: float) -> RigSettings:
    """What a design is matched to when it is given no rig: an ideal tension source and a
    frame every loop period (``rate_hz`` [Hz]), exposed when it is given, with a real camera's
    noise (:data:`CAMERA_NOISE_STD`). Never an exact sensor: a design that trusts its frames to
    1e-5 rad diverges on a camera's (``docs/controller.md``, "Built without a rig")."""
    sensor = SensorSettings(rate_hz=rate_hz, noise_std=CAMERA_NOISE_STD)
    return RigSettings(sensor=sensor, name="default")


class Camera:
    """Sampled, delayed, noisy camera with dropped frames (module docstring).

    Parameters
    ----------
    sensor : SensorSettings
        Rate, latency, noise, dropout and seed (``rate_hz`` must not be None).
    """

    def __init__(self, sensor: SensorSettings) -> None:
        if sensor.rate_hz is None:
            raise ConfigError("Camera needs sensor.rate_hz (None means exact feedback)")
        self.sensor = sensor
        self.period = 1.0 / sensor.rate_hz
        self._rng = np.random.default_rng(sensor.seed)
        self._queue: deque[tuple[float, Frame]] = deque()  # (arrival time [s], frame)
        self._next = 0.0
        self.last: Frame | None = None

    def due(self, t: float) -> bool:
        """True when a frame is to be exposed at time ``t`` [s]."""
        return t >= self._next - 1e-12

    def expose(self, t: float, u: FloatArray) -> None:
        """Take a frame of the true curvature ``u`` (2,) [rad] at time ``t`` [s]."""
        self._next += self.period
        s = self.sensor
        if s.dropout and self._rng.random() < s.dropout:
            return
        noise = self._rng.normal(0.0, s.noise_std, 2) if s.noise_std else np.zeros(2)
        self._queue.append((t + s.latency_s, Frame(t, np.asarray(u, dtype=float) + noise)))

    def receive(self, t: float) -> Frame | None:
        """The newest frame that has arrived by time ``t`` and was not received yet."""
        out = None
        while self._queue and self._queue[0][0] <= t + 1e-12:
            out = self._queue.popleft()[1]
        if out is not None:
            self.last = out
        return out


class StepperBank:
    """The rig's stepper motors (module docstring): their positions, and the tendon travel
    they have reeled in, which the plant turns into tensions on its series-elastic tendons
    (:class:`~softwrist.simulation.plant.Drive`).

    Parameters
    ----------
    actuation : ActuationSettings
        Stepper and tendon settings (``mode`` "stepper").
    count : int
        Number of motors (one per tendon).
    """

    def __init__(self, actuation: ActuationSettings, count: int) -> None:
        self.cfg = actuation.stepper
        self.k_t = actuation.spring.k_t_n_per_m
        self._spm = self.cfg.steps_per_metre
        n = count
        self._pos = [0.0] * n  # continuous motor position [microsteps]
        self._vel = [0.0] * n  # [microsteps / s]
        self._tgt = [0.0] * n
        self.travel = [0.0] * n  # quantised travel [m]

    @property
    def drive(self) -> Drive:
        """The travel reeled in now, on tendons of stiffness k_t."""
        return Drive(travel=tuple(self.travel), k_t=self.k_t)

    def reset(self, travel: FloatArray) -> None:
        """Put the motors at rest at ``travel`` (N_t,) [m]."""
        self._pos = [float(x) for x in np.rint(np.asarray(travel) * self._spm)]
        self._vel = [0.0] * len(self._pos)
        self._tgt = list(self._pos)
        self.travel = [p / self._spm for p in self._pos]

    def command(self, travel: FloatArray) -> None:
        """New motor targets: tendon travel (N_t,) [m], rounded to microsteps and clipped."""
        lo, hi = float(self.cfg.min_position_steps), float(self.cfg.max_position_steps)
        steps = np.rint(np.asarray(travel, dtype=float) * self._spm).tolist()
        self._tgt = [min(max(x, lo), hi) for x in steps]  # np.clip's result, a tenth the cost

    def motors(self) -> tuple[list[float], list[float], list[float]]:
        """Motor positions [microsteps], speeds [microsteps / s] and targets [microsteps],
        each of length N_t (copies), for an integrator that moves the motors itself."""
        return list(self._pos), list(self._vel), list(self._tgt)

    def set_motors(self, pos: list[float], vel: list[float], travel: list[float]) -> None:
        """Set the motor positions, speeds and quantised travel [m] that such an integrator
        reached (:meth:`advance`'s arithmetic, so ``travel`` is ``round(pos) / steps_per_m``)."""
        self._pos, self._vel, self.travel = list(pos), list(vel), list(travel)

    @property
    def position(self) -> FloatArray:
        """Motor positions (N_t,) [microsteps]."""
        return np.asarray(self._pos)

    def advance(self, dt: float) -> None:
        """Move the motors for ``dt`` [s] and quantise the travel to whole microsteps.

        Each motor follows the time-optimal trapezoidal law of
        :func:`~softwrist.model.actuation.step_towards` in discrete time: its speed moves by at
        most A dt towards sign(d) min(V, sqrt(2 A |d|)), d the distance to go. (The exact
        phase-by-phase integration of ``step_towards`` costs ~0.7 ms a call, too slow here.)
        """
        vmax, amax = self.cfg.max_speed_steps_s, self.cfg.max_accel_steps_s2
        dv = amax * dt
        for i, (p, v, tgt) in enumerate(zip(self._pos, self._vel, self._tgt, strict=True)):
            d = tgt - p
            if d == 0.0 and v == 0.0:
                continue
            if abs(d) <= abs(v) * dt and abs(v) <= dv:
                self._pos[i], self._vel[i] = tgt, 0.0
            else:
                want = math.copysign(min(vmax, math.sqrt(2.0 * amax * abs(d))), d)
                v = v + max(-dv, min(dv, want - v))
                self._pos[i], self._vel[i] = p + v * dt, v
            self.travel[i] = float(round(self._pos[i])) / self._spm
