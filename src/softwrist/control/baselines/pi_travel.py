"""PI on tendon travel: static feedforward from the reference plus integral camera correction.

The first controller a practitioner builds for stepper-driven series-elastic tendons. The
commanded pose is the reference corrected by the camera,

    u_c(t) = r(t) + Kp e_k + z_k,     e_k = r(t_k) - u_meas,k,     z_k = z_{k-1} + Ki e_k dt_k,

with e_k the error of frame k against the reference at the frame's exposure time t_k (so the
latency is not mistaken for an error) and dt_k the time between exposures; z is clipped to
+-``z_max``. The tendons are then set for the statics of the model at u_c:

    Q = kb u_c + grad V(u_c),   F = alloc(Q),   x = B^T u_c + F / k_t,

so that, were the model exact and the wrist at rest at u_c, the tendons would pull with F
and kb u_c = B F would hold. No model dynamics (inertia, damping) and no state estimate.
Gains: Kp [-], Ki [1/s].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from softwrist.control.baselines.common import ActuationModel, BaselineRig
from softwrist.control.command import Command, Frame, PathLike
from softwrist.errors import ConfigError
from softwrist.model.params import WristParams, check_range

__all__ = ["PITravel", "PITravelGains"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PITravelGains:
    """Gains of :class:`PITravel`.

    Attributes
    ----------
    kp : float
        Proportional gain on the frame's error [-].
    ki : float
        Integral gain [1/s].
    z_max : float
        Clip of the integral correction per axis [rad] (anti-windup).
    """

    kp: float = 0.0
    ki: float = 1.0
    z_max: float = 0.3

    def __post_init__(self) -> None:
        check_range("pi_travel.kp", self.kp, 0.0, 10.0)
        check_range("pi_travel.ki", self.ki, 0.0, 1e3, unit="1/s")
        check_range("pi_travel.z_max", self.z_max, 0.0, 1.6, unit="rad")


class PITravel:
    """Feedforward tendon travel plus a PI correction from the camera (module docstring).

    Parameters
    ----------
    model : WristParams
        The controller's model (stiffness, gravity, tendons).
    rig : BaselineRig
        Loop and actuation numbers.
    gains : PITravelGains
        Kp, Ki and the anti-windup clip.
    """

    def __init__(
        self, model: WristParams, rig: BaselineRig, gains: PITravelGains | None = None
    ) -> None:
        self.Ts = rig.Ts
        self.gains = gains or PITravelGains()
        self.act = ActuationModel(model, rig)
        self._path: PathLike | None = None

    def reset(self, path: PathLike) -> None:
        """Start at rest on the path's start with no correction, following ``path``."""
        self._path = path
        self.z = np.zeros(2)
        self._p = np.zeros(2)
        self._last: tuple[float, FloatArray] | None = None
        self.act.quantiser.reset()

    def follow(self, path: PathLike) -> None:
        """Follow ``path`` from now on, keeping the integral."""
        self._path = path

    def _frame(self, frame: Frame) -> None:
        assert self._path is not None
        t_e = float(frame.t_exposure)
        if self._last is not None and t_e <= self._last[0]:
            return
        dt = self.Ts if self._last is None else t_e - self._last[0]
        u_m = np.asarray(frame.u, dtype=float)
        e = self._path(np.array([t_e]))[0][0] - u_m
        g = self.gains
        self.z = np.clip(self.z + g.ki * e * dt, -g.z_max, g.z_max)
        self._p = g.kp * e
        self._last = (t_e, u_m)

    def update(self, t: float, frame: Frame | None) -> Command:
        """One inner step at time ``t`` [s] with the newest camera frame (or None)."""
        if self._path is None:
            raise ConfigError("controller used before reset(path)")
        if frame is not None:
            self._frame(frame)
        r, _, rdd = self._path(np.array([t]))
        u_c = r[0] + self._p + self.z
        f = self.act.allocate(self.act.static_torque(u_c))
        travel = self.act.travel(u_c, f)
        u_est = self._last[1] if self._last is not None else r[0]
        return Command(tensions=f, travel=travel, u_est=u_est, v=rdd[0])
