"""The controllers of ``softwrist run`` by name, matched to the rig loop's rate and hardware."""

from __future__ import annotations

import importlib
import math
from dataclasses import replace
from typing import cast

from softwrist.control.command import Controller2D
from softwrist.control.inverse_dynamics import IDMPC, IDMPCSettings
from softwrist.control.robust import RobustController, RobustSettings
from softwrist.errors import ConfigError
from softwrist.model.actuation import StepperConfig, TendonSpringConfig
from softwrist.model.params import WristParams
from softwrist.simulation.closed_loop import PlanarController

__all__ = ["CONTROLLERS", "RIG_TS", "make_controller"]


#: Names accepted by :func:`make_controller` (besides ``module:function``).
CONTROLLERS = ("robust", "idmpc")
#: Default MPC sample time on the rig [s] (see make_controller).
RIG_TS = 0.05


def make_controller(
    spec: str,
    model: WristParams,
    gamma: float,
    *,
    ts: float = RIG_TS,
    alpha_max: float = math.pi / 4,
    pretension: float = 1.0,
    rate_hz: float = 100.0,
    camera_hz: float = 30.0,
    stepper: StepperConfig | None = None,
    spring: TendonSpringConfig | None = None,
) -> PlanarController | Controller2D:
    """The rig's controller by name: ``robust``, ``idmpc`` or ``package.module:factory``.

    ``robust`` is the default design of the simulator (:mod:`softwrist.control.robust`) matched
    to the loop: its inner period ``1 / rate_hz``, its MPC every 10 ms or every cycle if slower,
    with p = 20 (a 0.2 s horizon at 100 Hz), the camera rate ``camera_hz``, the motors
    ``stepper`` and the tendons ``spring``; it steers the tendon travel and returns a
    ``Controller2D``.

    ``idmpc`` is the paper's ID-MPC with Ts = ``ts`` (default 50 ms: about one and a half camera
    frames, so every outer step sees a fresh measurement, and a 0.5 s horizon with p = 10) and
    its soft bound 0.03 rad inside the safety limit ``alpha_max`` [rad]. A factory is called as
    ``factory(model=..., gamma=..., ts=..., alpha_max=..., pretension=...)`` and must return an
    object with the ``PlanarController`` protocol.
    """
    if spec == "robust":
        return _robust(model, alpha_max, pretension, rate_hz, camera_hz, stepper, spring)
    if spec == "idmpc":
        settings = IDMPCSettings(
            Ts=ts,
            alpha_max=max(alpha_max - 0.03, 0.01),
            pretension=pretension,
            linearization="predicted",
        )
        return cast(PlanarController, IDMPC(model, settings, gamma))
    if ":" not in spec:
        raise ConfigError(
            f"unknown controller {spec!r}; allowed: {', '.join(CONTROLLERS)} or module:function"
        )
    module, _, name = spec.partition(":")
    try:
        factory = getattr(importlib.import_module(module), name) if module and name else None
    except (ImportError, AttributeError, ValueError) as exc:
        raise ConfigError(f"controller {spec!r} not found: {exc}") from None
    if not callable(factory):
        raise ConfigError(f"controller {spec!r} is not a function (module:function)")
    try:
        ctrl = factory(model=model, gamma=gamma, ts=ts, alpha_max=alpha_max, pretension=pretension)
    except Exception as exc:  # the user's code: any failure is reported, not a traceback
        raise ConfigError(
            f"controller factory {spec!r} failed: {type(exc).__name__}: {exc!s:.200}"
        ) from None
    if not (hasattr(ctrl, "update") or hasattr(ctrl, "step")):
        raise ConfigError(
            f"controller factory {spec!r} returned a {type(ctrl).__name__}, not a controller "
            "(it needs update() of Controller2D or step() of PlanarController)"
        )
    return cast(PlanarController | Controller2D, ctrl)


def _robust(
    model: WristParams,
    alpha_max: float,
    pretension: float,
    rate_hz: float,
    camera_hz: float,
    stepper: StepperConfig | None,
    spring: TendonSpringConfig | None,
) -> RobustController:
    """The robust design for the loop (see :func:`make_controller`): the simulator's defaults
    (``RobustSettings()``) with the loop's rates, limits and hardware."""
    st, sp = stepper or StepperConfig(), spring or TendonSpringConfig()
    inner = 1.0 / rate_hz
    base = RobustSettings()
    mpc = replace(
        base.mpc,
        Ts=inner * max(round(base.mpc.Ts / inner), 1),
        alpha_max=max(alpha_max - 0.03, 0.01),
        pretension=pretension,
    )
    settings = replace(
        base,
        Ts=inner,
        mpc=mpc,
        # At the rig's 100 Hz (the serial link's rate) the observer's correction is smoothed
        # over five periods and the travel moves only a full microstep from its last value:
        # with the simulator's 10 ms / half a step the undamped wrist on the virtual rig holds
        # a 1 Hz, 7 mrad limit cycle at kb x 0.7 (measured with softwrist run --virtual).
        observer=replace(
            base.observer, rate_hz=camera_hz, smoothing_s=max(base.observer.smoothing_s, 5 * inner)
        ),
        hysteresis=1.0,
        pretension=pretension,
        tendon_stiffness=sp.k_t_n_per_m,
        stepper=True,
        step_size=1.0 / st.steps_per_metre,
        stepper_accel=st.max_accel_steps_s2 / st.steps_per_metre,
    )
    return RobustController(model, settings)
