"""Baseline controllers of both bending angles, to compare the default design against.

Each is a :class:`~softwrist.control.command.Controller2D` (``docs/baselines.md``):

* ``pi-travel``: static feedforward tendon travel from the reference plus a PI correction
  from the camera (:mod:`.pi_travel`);
* ``computed-torque``: PD on the Kalman estimate through the inverse dynamics at 1 kHz
  (:mod:`.computed_torque`);
* ``sliding-mode``: first-order sliding mode with a boundary layer (:mod:`.sliding_mode`);
* ``mrac``: adaptive computed torque with an online stiffness (:mod:`.mrac`);
* ``nmpc``: nonlinear MPC with CasADi/IPOPT at 20 Hz (:mod:`.nmpc`, needs the ``nmpc`` extra).

They share the rig numbers (:class:`~.common.BaselineRig`), the allocation and tendon travel
(:class:`~.common.ActuationModel`) and, for the state-feedback designs, the delay-compensated
Kalman filter (:class:`~.estimator.LatencyKalman`). The control layer never sees the simulator's
settings: the caller passes the rig as a :class:`~.common.BaselineRig`.
"""

from __future__ import annotations

from softwrist.control.baselines.common import BaselineRig
from softwrist.control.baselines.computed_torque import ComputedTorque, ComputedTorqueGains
from softwrist.control.baselines.mrac import MRAC, MRACGains
from softwrist.control.baselines.nmpc import NMPC, NMPCSettings
from softwrist.control.baselines.pi_travel import PITravel, PITravelGains
from softwrist.control.baselines.sliding_mode import SlidingMode, SlidingModeGains
from softwrist.control.command import Controller2D
from softwrist.errors import ConfigError
from softwrist.model.params import WristParams

__all__ = ["BASELINES", "BaselineRig", "Gains", "make_baseline"]

#: Names accepted by :func:`make_baseline`, with a one-line description each.
BASELINES = {
    "pi-travel": "feedforward tendon travel (statics) + PI correction from the camera",
    "computed-torque": "PD on the Kalman estimate through the inverse dynamics, 1 kHz",
    "sliding-mode": "sliding-mode control with a boundary layer on the Kalman estimate",
    "mrac": "adaptive computed torque with online stiffness (Slotine-Li)",
    "nmpc": "nonlinear MPC, CasADi/IPOPT at 20 Hz (needs the nmpc extra)",
}

Gains = PITravelGains | ComputedTorqueGains | SlidingModeGains | MRACGains | NMPCSettings


def make_baseline(
    name: str, model: WristParams, rig: BaselineRig, gains: object | None = None
) -> Controller2D:
    """A baseline by name (see :data:`BASELINES`) with its tuned gains (``docs/baselines.md``).

    Parameters
    ----------
    name : str
        A key of :data:`BASELINES`.
    model : WristParams
        The controller's model of the wrist (the plant may differ).
    rig : BaselineRig
        Loop period, actuation and camera numbers.
    gains : object or None
        The design's gains dataclass (for example :class:`ComputedTorqueGains`); None: the
        tuned defaults.

    Raises
    ------
    ConfigError
        For an unknown name, gains of another design, or ``nmpc`` without CasADi.
    """
    table: dict[str, tuple[type, type]] = {
        "pi-travel": (PITravel, PITravelGains),
        "computed-torque": (ComputedTorque, ComputedTorqueGains),
        "sliding-mode": (SlidingMode, SlidingModeGains),
        "mrac": (MRAC, MRACGains),
        "nmpc": (NMPC, NMPCSettings),  # CasADi is imported only when one is built
    }
    if name not in table:
        raise ConfigError(f"unknown baseline {name!r}; allowed: {', '.join(BASELINES)}")
    cls, gains_cls = table[name]
    if gains is not None and not isinstance(gains, gains_cls):
        got = type(gains).__name__
        raise ConfigError(f"baseline {name!r} takes {gains_cls.__name__}, not {got}")
    ctrl: Controller2D = cls(model, rig, gains)
    return ctrl
