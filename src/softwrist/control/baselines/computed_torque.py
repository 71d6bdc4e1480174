"""Computed-torque control: PD on the estimated state through the model's inverse dynamics.

At 1 kHz, with the Kalman estimate (u_hat, u_hat') and the reference (r, r', r''):

    v = r'' + Kd (r' - u_hat') + Kp (r - u_hat),        Kp = omega^2,  Kd = 2 zeta omega,
    Q = M(u_hat) v + c(u_hat, u_hat') + kb u_hat + beta u_hat' + grad V(u_hat),

so that on the exact model with exact state feedback and an ideal tension source the error
e = r - u obeys e'' + Kd e' + Kp e = 0 (poles -omega (zeta +- sqrt(zeta^2 - 1))). On
series-elastic tendons anchored at the reference the tendons add K_t e to the restoring
torque. Gains: omega [rad/s], zeta [-].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from softwrist.control.baselines.common import BaselineRig
from softwrist.control.baselines.feedback import Reference3, StateFeedbackBaseline
from softwrist.model.params import WristParams, check_range

__all__ = ["ComputedTorque", "ComputedTorqueGains"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ComputedTorqueGains:
    """Gains of :class:`ComputedTorque`: bandwidth ``omega`` [rad/s] and damping ``zeta``."""

    omega: float = 10.0
    zeta: float = 0.7

    def __post_init__(self) -> None:
        check_range("computed_torque.omega", self.omega, 0.0, 1e4, low_open=True, unit="rad/s")
        check_range("computed_torque.zeta", self.zeta, 0.0, 100.0, low_open=True)

    @property
    def kp(self) -> float:
        """Kp = omega^2 [1/s^2]."""
        return self.omega**2

    @property
    def kd(self) -> float:
        """Kd = 2 zeta omega [1/s]."""
        return 2.0 * self.zeta * self.omega


class ComputedTorque(StateFeedbackBaseline):
    """Computed-torque controller (module docstring).

    Parameters
    ----------
    model : WristParams
        The controller's model.
    rig : BaselineRig
        Loop and actuation numbers.
    gains : ComputedTorqueGains
        omega, zeta.
    """

    def __init__(
        self, model: WristParams, rig: BaselineRig, gains: ComputedTorqueGains | None = None
    ) -> None:
        super().__init__(model, rig)
        self.gains = gains or ComputedTorqueGains()

    def law(
        self, t: float, u: FloatArray, ud: FloatArray, ref: Reference3
    ) -> tuple[FloatArray, FloatArray]:
        """Q and v of the module docstring."""
        r, rd, rdd = ref
        g = self.gains
        v = rdd + g.kd * (rd - ud) + g.kp * (r - u)
        return self.act.inverse_dynamics(u, ud, v), v
