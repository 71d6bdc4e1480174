"""Model-reference adaptive control of the stiffness (Slotine-Li adaptive computed torque).

The reference model is the path generator itself (its quintic gives r, r', r''). With the
estimate's error u~ = u_hat - r, the sliding variable s = u~' + lambda u~ and the reference
acceleration a_r = r'' - lambda u~',

    v = a_r - k_d s,
    Q = M(u_hat) v + c(u_hat, u_hat') + kb_hat u_hat + beta u_hat' + grad V(u_hat),
    kb_hat' = -gamma u_hat . s,     kb_hat clipped to [kb / 5, 5 kb].

On a plant M u'' + c + kb u + beta u' + grad V = Q whose only error is the stiffness, the
error obeys M (s' + k_d s) = (kb_hat - kb) u, and V = s^T M s / 2 + (kb_hat - kb)^2 / (2 gamma)
has V' = -k_d s^T M s <= 0: s -> 0 and, while u != 0 (a held pose is excitation enough),
kb_hat -> kb. The filter is advanced with v, the double integrator the adapted model makes
of the wrist. Gains: lambda [1/s], k_d [1/s] (= lambda by default), gamma [N m / rad^3]
(kb_hat moves by gamma (u . s) [N m / rad] per second).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from softwrist.control.baselines.common import BaselineRig
from softwrist.control.baselines.feedback import Reference3, StateFeedbackBaseline
from softwrist.model.params import WristParams, check_range

__all__ = ["MRAC", "MRACGains"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class MRACGains:
    """Gains of :class:`MRAC`.

    Attributes
    ----------
    lam : float
        Slope of the sliding variable [1/s].
    kd : float or None
        Gain on s [1/s] (None: equal to ``lam``).
    gamma : float
        Adaptation gain [N m / rad^3]: kb_hat changes by gamma (u . s) per second.
    """

    lam: float = 5.0
    kd: float | None = None
    gamma: float = 1.0

    def __post_init__(self) -> None:
        check_range("mrac.lam", self.lam, 0.0, 1e4, low_open=True, unit="1/s")
        if self.kd is not None:
            check_range("mrac.kd", self.kd, 0.0, 1e4, low_open=True, unit="1/s")
        check_range("mrac.gamma", self.gamma, 0.0, 1e6)


class MRAC(StateFeedbackBaseline):
    """Adaptive computed torque with online stiffness (module docstring).

    Parameters
    ----------
    model : WristParams
        The controller's model (its stiffness is the adaptation's start).
    rig : BaselineRig
        Loop and actuation numbers.
    gains : MRACGains
        lambda, k_d, gamma.
    """

    def __init__(self, model: WristParams, rig: BaselineRig, gains: MRACGains | None = None):
        super().__init__(model, rig)
        self.gains = gains or MRACGains()
        self.kb0 = float(model.stiffness)
        self.kb_hat = self.kb0

    def reset_law(self) -> None:
        """Start the adaptation from the model's stiffness."""
        self.kb_hat = self.kb0

    def law(
        self, t: float, u: FloatArray, ud: FloatArray, ref: Reference3
    ) -> tuple[FloatArray, FloatArray]:
        """Q and v of the module docstring; integrates kb_hat over one period ``Ts``."""
        r, rd, rdd = ref
        g = self.gains
        kd = g.lam if g.kd is None else g.kd
        ue, ued = u - r, ud - rd
        s = ued + g.lam * ue
        v = rdd - g.lam * ued - kd * s
        q = self.act.inverse_dynamics(u, ud, v) + (self.kb_hat - self.kb0) * u
        kb = self.kb_hat - g.gamma * float(u @ s) * self.Ts
        self.kb_hat = min(max(kb, 0.2 * self.kb0), 5.0 * self.kb0)
        return q, v
