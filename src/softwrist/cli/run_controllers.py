"""The controller of ``softwrist run``: a design of the one registry matched to the rig loop, or a
user's factory given as ``package.module:function``."""

from __future__ import annotations

import importlib
import math
import re

from softwrist.control.command import Controller2D
from softwrist.control.planar_adapter import PosePolicy
from softwrist.errors import ConfigError
from softwrist.model.actuation import StepperConfig, TendonSpringConfig
from softwrist.model.params import WristParams
from softwrist.simulation import controllers
from softwrist.simulation.rig import (
    CAMERA_LATENCY_S,
    CAMERA_NOISE_STD,
    ActuationSettings,
    RigSettings,
)
from softwrist.simulation.scenarios import SensorSettings

__all__ = ["loop_rig", "make_controller"]

#: A dotted module name (``package.module``), as ``--design MODULE:FUNCTION`` takes it.
_DOTTED = re.compile(r"[A-Za-z_]\w*(\.[A-Za-z_]\w*)*")


def loop_rig(
    camera_hz: float, stepper: StepperConfig | None, spring: TendonSpringConfig | None
) -> RigSettings:
    """The rig loop's hardware as the registry reads it: steppers on series-elastic tendons and
    a camera at ``camera_hz`` with the rig camera's latency (33 ms) and noise (1 mrad)."""
    act = ActuationSettings(
        mode="stepper", stepper=stepper or StepperConfig(), spring=spring or TendonSpringConfig()
    )
    return RigSettings(
        act,
        SensorSettings(rate_hz=camera_hz, latency_s=CAMERA_LATENCY_S, noise_std=CAMERA_NOISE_STD),
    )


def make_controller(
    spec: str,
    model: WristParams,
    gamma: float,
    *,
    ts: float | None = None,
    alpha_max: float = math.pi / 4,
    pretension: float = 1.0,
    rate_hz: float = 100.0,
    camera_hz: float = 30.0,
    stepper: StepperConfig | None = None,
    spring: TendonSpringConfig | None = None,
    pose: PosePolicy | None = None,
) -> Controller2D:
    """The rig's controller: a name of :data:`~softwrist.simulation.controllers.CONTROLLERS`
    (:func:`~softwrist.simulation.controllers.make_controller` at the loop's rate, limits and
    hardware) or ``package.module:factory``, called as ``factory(model=..., gamma=..., ts=...,
    alpha_max=..., pretension=..., rate_hz=...)``, which must return a ``Controller2D`` whose
    ``Ts`` is ``1 / rate_hz``. The paper's design runs with the registry's defaults, as in
    simulation (its travel at the reference pose, its rate by the finite difference of the
    frames: :mod:`softwrist.control.planar_adapter`); ``pose`` chooses another pose policy."""
    if ":" not in spec:
        if spec not in controllers.CONTROLLERS and spec != "idmpc":
            allowed = ", ".join(controllers.CONTROLLERS)
            raise ConfigError(f"unknown controller {spec!r}; allowed: {allowed} or module:function")
        return controllers.make_controller(
            spec, model, gamma, loop_rig(camera_hz, stepper, spring), rate_hz,
            ts=ts, alpha_max=alpha_max, pretension=pretension, pose=pose,
        )  # fmt: skip
    module, _, name = spec.partition(":")
    if not (_DOTTED.fullmatch(module) and name.isidentifier()):
        raise ConfigError(f"controller {spec!r}: not a module:function (a dotted module name on "
                          "the Python path, a colon, a function name)")  # fmt: skip
    try:
        factory = getattr(importlib.import_module(module), name) if module and name else None
    except (ImportError, AttributeError, ValueError) as exc:
        raise ConfigError(f"controller {spec!r} not found: {exc}") from None
    if not callable(factory):
        raise ConfigError(f"controller {spec!r} is not a function (module:function)")
    try:
        ctrl = factory(model=model, gamma=gamma, ts=ts, alpha_max=alpha_max,
                       pretension=pretension, rate_hz=rate_hz)  # fmt: skip
    except (Exception, SystemExit) as exc:  # the user's code: any failure is reported
        raise ConfigError(
            f"controller factory {spec!r} failed: {type(exc).__name__}: {exc!s:.200}"
        ) from None
    if not (hasattr(ctrl, "update") and hasattr(ctrl, "reset") and hasattr(ctrl, "Ts")):
        raise ConfigError(
            f"controller factory {spec!r} returned a {type(ctrl).__name__}, not a controller "
            "(it needs Ts, reset() and update() of Controller2D)"
        )
    return ctrl
