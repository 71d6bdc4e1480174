"""Sliding-mode control on the estimated state, with a boundary layer.

Sliding variable per axis, with e = r - u_hat the tracking error of the estimate,

    s = e' + lambda e                                   [rad/s],

and the law (first-order SMC through the model's inverse dynamics)

    v = r'' + lambda e' + K sat(s / phi),   sat(y) = clip(y, -1, 1),
    Q = M(u_hat) v + c(u_hat, u_hat') + kb u_hat + beta u_hat' + grad V(u_hat).

On the exact model with exact state and an ideal tension source s' = -K sat(s / phi): outside
the boundary layer |s| falls at the constant rate K, so it reaches |s| = phi at the finite time
(|s(0)| - phi) / K; inside, s decays as exp(-K t / phi); on the surface e decays as
exp(-lambda t). Model errors up to M K in torque are rejected outside the layer. Gains:
lambda [1/s], K [rad/s^2], phi [rad/s].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from softwrist.control.baselines.common import BaselineRig
from softwrist.control.baselines.feedback import Reference3, StateFeedbackBaseline
from softwrist.model.params import WristParams, check_range

__all__ = ["SlidingMode", "SlidingModeGains"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SlidingModeGains:
    """Gains of :class:`SlidingMode`: surface slope ``lam`` [1/s], switching gain ``k``
    [rad/s^2] and boundary-layer width ``phi`` [rad/s]."""

    lam: float = 5.0
    k: float = 5.0
    phi: float = 0.5

    def __post_init__(self) -> None:
        check_range("sliding_mode.lam", self.lam, 0.0, 1e4, low_open=True, unit="1/s")
        check_range("sliding_mode.k", self.k, 0.0, 1e6, unit="rad/s^2")
        check_range("sliding_mode.phi", self.phi, 0.0, 1e3, low_open=True, unit="rad/s")


class SlidingMode(StateFeedbackBaseline):
    """Sliding-mode controller (module docstring).

    Parameters
    ----------
    model : WristParams
        The controller's model.
    rig : BaselineRig
        Loop and actuation numbers.
    gains : SlidingModeGains
        lambda, K, phi.
    """

    def __init__(
        self, model: WristParams, rig: BaselineRig, gains: SlidingModeGains | None = None
    ) -> None:
        super().__init__(model, rig)
        self.gains = gains or SlidingModeGains()
        self.s = np.zeros(2)

    def reset_law(self) -> None:
        """Clear the last sliding variable."""
        self.s = np.zeros(2)

    def law(
        self, t: float, u: FloatArray, ud: FloatArray, ref: Reference3
    ) -> tuple[FloatArray, FloatArray]:
        """Q and v of the module docstring (the sliding variable is kept in ``s``)."""
        r, rd, rdd = ref
        g = self.gains
        e, ed = r - u, rd - ud
        self.s = ed + g.lam * e
        v = rdd + g.lam * ed + g.k * np.clip(self.s / g.phi, -1.0, 1.0)
        return self.act.inverse_dynamics(u, ud, v), v
