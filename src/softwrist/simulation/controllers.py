"""Controller registry: every design compared on the realistic plant, by name.

* ``robust`` (the default): 2-D ID-MPC at 100 Hz on its own plan, 1 kHz inverse dynamics,
  tendon travel from the plan (the series-elastic tendons hold the wrist to it), and a
  delay-compensated extended-state observer with online stiffness tracking;
* ``robust-no-stiffness``: the same without the stiffness tracking (constant-disturbance ESO);
* ``robust-no-latency``: the same without the prediction across the camera latency;
* ``fast-offset-free``: the paper's ID-MPC at 100 Hz with MATLAB's offset-free output-disturbance
  Kalman estimator, feedback linearisation at 1 kHz on the measured state;
* ``paper``: the paper's ID-MPC (Ts = 0.1 s, measured-state feedback linearisation);
* the baselines a practitioner would build first (:mod:`softwrist.control.baselines`):
  ``pi-travel``, ``computed-torque``, ``sliding-mode``, ``mrac`` and ``nmpc``.

Planar designs (``paper``, ``fast-offset-free``) control one bending plane (``gamma``); the
robust designs control both bending angles.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace

from softwrist.control.angle_estimator import EstimatorConfig
from softwrist.control.baselines import BASELINES, BaselineRig, make_baseline
from softwrist.control.command import Controller2D
from softwrist.control.disturbance_observer import ObserverSettings
from softwrist.control.inverse_dynamics import IDMPC, IDMPCSettings
from softwrist.control.planar_adapter import (
    DEFAULT_POSE,
    PlanarAdapter,
    PlanarSettings,
    PosePolicy,
)
from softwrist.control.rate_damping import RateDampingSettings
from softwrist.control.robust import RobustController, RobustSettings
from softwrist.errors import ConfigError
from softwrist.model.params import WristParams
from softwrist.simulation.rig import RigSettings, default_rig, feedback_sensor

__all__ = [
    "CONTROLLERS",
    "DEFAULT_CONTROLLER",
    "DEFAULT_POSE",
    "baseline_rig",
    "make_controller",
    "robust_settings",
]

#: Names accepted by :func:`make_controller`, with a one-line description each.
CONTROLLERS = {
    "robust": "2-D ID-MPC 100 Hz + delay-compensated ESO + stiffness tracking (default)",
    "robust-no-stiffness": "robust without the online stiffness tracking",
    "robust-no-latency": "robust without the prediction across the camera latency",
    "fast-offset-free": "paper's ID-MPC at 100 Hz with MATLAB's offset-free estimator",
    "paper": "the paper's ID-MPC (Ts 0.1 s, feedback linearisation on the measurement)",
    **BASELINES,
}
DEFAULT_CONTROLLER = "robust"
#: The designs with the robust controller's inner loop (and its options, gyro damping).
ROBUST_DESIGNS = ("robust", "robust-no-stiffness", "robust-no-latency")


def check_gyro_damping(name: str, gyro_damping: RateDampingSettings | None) -> None:
    """Refuse gyro damping for a design ``name`` that has no place for it (ConfigError)."""
    if gyro_damping is not None and name not in ROBUST_DESIGNS:
        raise ConfigError(f"gyro damping is an option of the robust designs, not of {name!r}")


def robust_settings(
    rig: RigSettings,
    rate_hz: float = 1000.0,
    *,
    alpha_max: float | None = None,
    pretension: float | None = None,
    **observer: float,
) -> RobustSettings:
    """Robust-controller settings matched to the rig's actuation, its measurement (the camera,
    or the IMU estimate: :func:`~softwrist.simulation.rig.feedback_sensor`) and the loop rate.

    At the simulator's 1 kHz these are ``RobustSettings()`` with the rig's camera, tendons and
    motors. Below it (the rig loop's 100 Hz, what a 115200-baud link carries) the MPC period is
    the nearest multiple of the loop's, the observer's correction is smoothed over at least five
    periods and the travel moves only a full microstep from its last value: with the 1 kHz
    values the undamped wrist on the virtual rig holds a 1 Hz, 7 mrad limit cycle at kb x 0.7
    (measured with ``softwrist run --virtual``). ``alpha_max`` [rad] puts the MPC's soft bound
    0.03 rad inside that bending limit; ``pretension`` [N] replaces the default.
    """
    base = RobustSettings()
    s = feedback_sensor(rig)
    inner = 1.0 / rate_hz
    slow = inner > base.Ts * (1 + 1e-9)
    obs = ObserverSettings(
        rate_hz=s.rate_hz if s.rate_hz is not None else rate_hz,
        latency_s=s.latency_s,
        noise_std=max(s.noise_std, 1e-5),
    )
    if slow:
        obs = replace(obs, smoothing_s=max(obs.smoothing_s, 5 * inner))
    obs = replace(obs, **observer)
    mpc = replace(base.mpc, Ts=inner * max(round(base.mpc.Ts / inner), 1))
    if alpha_max is not None:
        mpc = replace(mpc, alpha_max=max(alpha_max - 0.03, 0.01))
    if pretension is not None:
        mpc = replace(mpc, pretension=pretension)
    st = rig.actuation.stepper
    stepper = rig.actuation.mode == "stepper"
    return replace(
        base,
        Ts=inner,
        mpc=mpc,
        observer=obs,
        pretension=base.pretension if pretension is None else pretension,
        hysteresis=1.0 if slow else base.hysteresis,
        stepper=stepper,
        tendon_stiffness=rig.actuation.spring.k_t_n_per_m,
        step_size=1.0 / st.steps_per_metre,
        stepper_accel=st.max_accel_steps_s2 / st.steps_per_metre if stepper else 0.0,
    )


def make_controller(
    name: str,
    model: WristParams,
    gamma: float = 0.0,
    rig: RigSettings | None = None,
    rate_hz: float = 1000.0,
    *,
    ts: float | None = None,
    alpha_max: float | None = None,
    pretension: float | None = None,
    pose: PosePolicy | None = None,
    estimator: EstimatorConfig | None = None,
    gyro_damping: RateDampingSettings | None = None,
) -> Controller2D:
    """A controller by name (see :data:`CONTROLLERS`): the one registry of designs, used by
    ``softwrist simulate``, ``softwrist run``, the campaigns, the benchmarks and the tests.

    Parameters
    ----------
    name : str
        A key of :data:`CONTROLLERS` (``idmpc``: a deprecated name of ``paper``).
    model : WristParams
        The controller's model of the wrist (the plant may differ).
    gamma : float
        Bending-plane azimuth [rad] of the planar designs (the robust ones follow any path).
    rig : RigSettings or None
        Actuation and camera the controller is matched to (None:
        :func:`~softwrist.simulation.rig.default_rig`, an ideal tension source and a frame
        every period with a real camera's 1 mrad noise; an exact sensor only when asked for,
        :func:`~softwrist.simulation.rig.ideal_preset`).
    rate_hz : float
        The loop's rate [Hz]: the controller's ``Ts`` is its period.
    ts : float or None
        MPC period of the planar designs [s] (None: the design's).
    alpha_max : float or None
        Bending limit [rad]: the MPC's soft bound and the planar travel's pose stay 0.03 rad
        inside it (None: the design's bound).
    pretension : float or None
        Tendon pretension [N] (None: the design's).
    pose : {"estimated", "predicted", "reference"} or None
        Pose policy of the planar designs' travel (None: the adapter's
        :data:`~softwrist.control.planar_adapter.DEFAULT_POSE`, in simulation and on the rig
        alike).
    estimator : EstimatorConfig or None
        The planar designs' Kalman filter of the frames (None: the adapter's default, the
        finite difference of the last two frames).
    gyro_damping : RateDampingSettings or None
        The robust designs' damping of the hand's S-bend mode from the hand gyro
        (:mod:`~softwrist.control.rate_damping`; None: off).

    Raises
    ------
    ConfigError
        For an unknown name.
    """
    if name == "idmpc":
        warnings.warn(
            "the design name 'idmpc' is deprecated: it is 'paper' now", FutureWarning, stacklevel=2
        )
        name = "paper"
    rig = default_rig(rate_hz) if rig is None else rig
    check_gyro_damping(name, gyro_damping)
    if name in ("paper", "fast-offset-free"):
        base = IDMPCSettings()
        if name == "fast-offset-free":
            base = IDMPCSettings(Ts=0.01, p=20, weight_alpha=10.0, weight_dv=0.01, estimator=True)
        settings = replace(
            base,
            Ts=base.Ts if ts is None else ts,
            alpha_max=base.alpha_max if alpha_max is None else max(alpha_max - 0.03, 0.01),
            pretension=base.pretension if pretension is None else pretension,
        )
        planar = PlanarSettings(
            Ts=1.0 / rate_hz,
            tendon_stiffness=rig.actuation.spring.k_t_n_per_m,
            pose=pose or DEFAULT_POSE,
            pose_bound=math.inf if alpha_max is None else max(alpha_max - 0.03, 0.0),
            estimator=estimator,
        )
        return PlanarAdapter(IDMPC(model, settings, gamma), model, planar)
    observer = {"robust-no-stiffness": {"stiffness_gain": 0.0},
                "robust-no-latency": {"latency_s": 0.0}, "robust": {}}  # fmt: skip
    if name in observer:
        rs = robust_settings(rig, rate_hz, alpha_max=alpha_max, pretension=pretension,
                             **observer[name])  # fmt: skip
        return RobustController(model, replace(rs, gyro_damping=gyro_damping))
    if name in BASELINES:
        return make_baseline(name, model, baseline_rig(rig, rate_hz, pretension))
    raise ConfigError(f"unknown controller {name!r}; allowed: {', '.join(CONTROLLERS)}")


def baseline_rig(
    rig: RigSettings, rate_hz: float = 1000.0, pretension: float | None = None
) -> BaselineRig:
    """The rig's numbers as the baselines of :mod:`softwrist.control.baselines` take them."""
    s, st = feedback_sensor(rig), rig.actuation.stepper
    stepper = rig.actuation.mode == "stepper"
    base = BaselineRig()
    return BaselineRig(
        Ts=1.0 / rate_hz,
        stepper=stepper,
        tendon_stiffness=rig.actuation.spring.k_t_n_per_m,
        step_size=1.0 / st.steps_per_metre if stepper else 0.0,
        stepper_accel=st.max_accel_steps_s2 / st.steps_per_metre if stepper else 0.0,
        camera_rate_hz=s.rate_hz,
        latency_s=s.latency_s,
        noise_std=s.noise_std,
        pretension=base.pretension if pretension is None else pretension,
    )
