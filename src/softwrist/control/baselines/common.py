"""What every baseline design shares: the rig numbers, tendon allocation and travel, the model.

Every baseline computes a generalised force Q [N m] (2,) on the curvature coordinates
u = (ux, uy) and realises it the same way as the default design
(:mod:`softwrist.control.robust`):

1. tensions F = alloc(Q) (N_t,) [N] by the smooth antagonistic-pair allocation (pretension
   F_pre, width w): for an opposing pair (n_j = -n_i) with net tension D = F_i - F_j fixed by
   Q,

       F_i = F_pre + (D + sqrt(D^2 + w^2)) / 2,    F_j = F_i - D,

   clipped to [0, F_max] (a tendon can only pull);
2. the series-elastic tendon travel x = B^T u_a + F / k_t [m] that gives F when the wrist is
   at the anchor pose u_a. The baselines anchor at the reference u_a = u_ref(t): the tendon
   springs (stiffness K_t = k_t B B^T, 0.9 N m/rad on the default wrist) then pull the wrist
   towards the reference at any frequency, which a 30 Hz camera cannot do. On the real wrist
   the tendons therefore apply B F + K_t (u_a - u);
3. the travel command moves in whole microsteps with a dead band (``hysteresis``), so that
   camera noise does not make the motors dither across a step boundary.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from softwrist.control.allocation import TendonAllocator
from softwrist.control.tendon_command import PairAllocation, TravelQuantiser
from softwrist.model.actuation import tendon_travel
from softwrist.model.compiled import CompiledWrist
from softwrist.model.dynamics import gravity_gradient
from softwrist.model.params import WristParams, check_range

__all__ = ["ActuationModel", "BaselineRig"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class BaselineRig:
    """The rig as the baselines see it: plain numbers, no simulation objects.

    Attributes
    ----------
    Ts : float
        Inner-loop period [s].
    stepper : bool
        True when the tendons are driven by travel through series-elastic tendons (the
        commanded travel acts); False for an ideal tension source (the tensions act).
    tendon_stiffness : float
        Series-elastic tendon stiffness k_t [N/m].
    step_size : float
        Tendon travel of one microstep [m] (0: no quantisation in the controller).
    stepper_accel : float
        Acceleration limit of the motors [m/s^2] of tendon travel (documentation; the
        baselines do not lead the stepper).
    camera_rate_hz : float or None
        Camera frame rate [Hz]; None: exact measurement at every step.
    latency_s : float
        Camera latency [s].
    noise_std : float
        Camera noise, standard deviation per component [rad].
    pretension : float
        Tendon pretension F_pre [N].
    smooth_width : float
        Width w of the smooth pair allocation [N].
    hysteresis : float
        Dead band of the travel command [microsteps].
    """

    Ts: float = 1e-3
    stepper: bool = False
    tendon_stiffness: float = 2000.0
    step_size: float = 0.0
    stepper_accel: float = 0.0
    camera_rate_hz: float | None = None
    latency_s: float = 0.0
    noise_std: float = 0.0
    pretension: float = 2.0
    smooth_width: float = 4.0
    hysteresis: float = 0.5

    def __post_init__(self) -> None:
        check_range("baseline.Ts", self.Ts, 0.0, 0.1, low_open=True, unit="s")
        check_range("baseline.tendon_stiffness", self.tendon_stiffness, 0.0, low_open=True)
        check_range("baseline.step_size", self.step_size, 0.0, 1e-2, unit="m")
        check_range("baseline.latency_s", self.latency_s, 0.0, 1.0, unit="s")
        check_range("baseline.noise_std", self.noise_std, 0.0, 1.0, unit="rad")
        check_range("baseline.pretension", self.pretension, 0.0, 1e3, unit="N")
        check_range("baseline.smooth_width", self.smooth_width, 0.0, 1e3, unit="N")
        if self.camera_rate_hz is not None:
            check_range("baseline.camera_rate_hz", self.camera_rate_hz, 0.0, 1e4, low_open=True)


class ActuationModel:
    """The controller's model of the wrist and of its tendons (module docstring).

    Parameters
    ----------
    model : WristParams
        The controller's wrist model.
    rig : BaselineRig
        Actuation numbers.
    """

    def __init__(self, model: WristParams, rig: BaselineRig) -> None:
        self.model = model
        self.rig = rig
        self.cw = CompiledWrist(model)
        self.allocator = TendonAllocator(model, rig.pretension)
        self.B = self.allocator.B
        self.K_t = rig.tendon_stiffness * (self.B @ self.B.T)
        self.f_max = float(model.tendons.tension_max)
        self._pairs = PairAllocation(self.allocator, rig.smooth_width, rig.pretension, self.f_max)
        self.quantiser = TravelQuantiser(rig.step_size, rig.hysteresis)

    def allocate(self, q: FloatArray) -> FloatArray:
        """Tendon tensions F (N_t,) [N] for the generalised force Q (2,) [N m]
        (:class:`~softwrist.control.tendon_command.PairAllocation`)."""
        return self._pairs(q)

    def static_torque(self, u: FloatArray) -> FloatArray:
        """kb u + grad V(u) [N m] (2,): the torque that holds the model at rest at ``u``."""
        q = self.cw.kb * np.asarray(u, dtype=float)
        if self.model.gravity_on:
            q = q + gravity_gradient(self.model, u)
        return np.asarray(q, dtype=float)

    def inverse_dynamics(self, u: FloatArray, ud: FloatArray, udd: FloatArray) -> FloatArray:
        """Q = M(u) u'' + c(u, u') + kb u + beta u' + grad V(u) [N m] (2,)."""
        q = np.array(self.cw.inverse_dynamics(u[0], u[1], ud[0], ud[1], udd[0], udd[1]))
        if self.model.gravity_on:
            q = q + gravity_gradient(self.model, u)
        return np.asarray(q, dtype=float)

    def travel(self, anchor: FloatArray, f: FloatArray) -> FloatArray:
        """Quantised travel x = B^T u_a + F / k_t (N_t,) [m] at the anchor pose u_a (2,)."""
        return self.quantiser(tendon_travel(f, self.B.T @ anchor, self.rig.tendon_stiffness))

    def applied(self, f: FloatArray, anchor: FloatArray, u: FloatArray) -> FloatArray:
        """The generalised force the model expects the tendons to apply at pose ``u`` [N m]:
        B F, plus K_t (u_a - u) when the tendons are driven by travel."""
        q = self.B @ f
        if self.rig.stepper:
            q = q + self.K_t @ (anchor - u)
        return np.asarray(q, dtype=float)

    def acceleration(self, u: FloatArray, ud: FloatArray, q: FloatArray) -> FloatArray:
        """u'' [rad/s^2] (2,) of the model at (u, u') under the applied force Q (2,) [N m]."""
        if self.model.gravity_on:
            q = q - gravity_gradient(self.model, u)
        return np.array(self.cw.acceleration(u[0], u[1], ud[0], ud[1], q[0], q[1]))
