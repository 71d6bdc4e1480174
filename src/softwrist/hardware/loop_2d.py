"""The rig loop with a two-dimensional controller (the robust design) instead of a planar one.

:class:`RigLoop2D` is :class:`~.loop.RigLoop` with a
:class:`~softwrist.control.command.Controller2D` (for example
:class:`~softwrist.control.robust.RobustController`): every cycle the controller is stepped with
the newest valid camera frame, as curvature ``u = alpha (cos gamma, sin gamma)`` with its
exposure time (the controller compensates the camera latency from it), and returns the tendon
travels that hold the wrist to its plan; the motor targets are those travels in microsteps,
``travel_i * steps_per_metre``. The reference is the loop's ``alpha_ref(t)`` along ``gamma``.

Everything else is the planar loop's: the in-plane angle estimator (for the safety limits and
the hold policy), holding the targets while the marker is lost, the supervisor, the safe stop
on any failure, the timing and the log (``v`` is the in-plane virtual acceleration of the plan).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from softwrist.control.command import Controller2D
from softwrist.control.paths import LinePath
from softwrist.control.reference import Reference
from softwrist.errors import ConfigError
from softwrist.hardware.loop import (
    Clock,
    FrameTracker,
    LoopConfig,
    Rig,
    RigLoop,
    _Cycle,
)
from softwrist.io import rig_log
from softwrist.io.rig_log import RigLogWriter
from softwrist.model.params import WristParams

__all__ = ["CurvatureFrame", "RigLoop2D"]

Image = NDArray[np.uint8]
NAN = float("nan")


@dataclass(frozen=True, eq=False)
class CurvatureFrame:
    """A tracked camera frame as a 2-D controller reads it.

    Attributes
    ----------
    t_exposure : float
        Exposure time of the frame on the loop's clock [s].
    u : ndarray, shape (2,)
        Tracked curvature (ux, uy) [rad].
    """

    t_exposure: float
    u: NDArray[np.float64]


class RigLoop2D(RigLoop):
    """The fixed-rate loop around a 2-D controller (module docstring).

    Parameters
    ----------
    rig, tracker, model, reference, config, clock, log
        As :class:`~.loop.RigLoop`.
    controller : Controller2D
        Stepped every cycle; its ``Ts`` must be the loop period ``1 / config.rate_hz``.
    """

    def __init__(
        self,
        rig: Rig,
        tracker: FrameTracker,
        controller: Controller2D,
        model: WristParams,
        reference: Reference,
        config: LoopConfig,
        clock: Clock,
        log: RigLogWriter | None = None,
    ) -> None:
        if abs(controller.Ts * config.rate_hz - 1.0) > 1e-9:
            raise ConfigError(
                f"controller period {controller.Ts:g} s is not the loop period "
                f"{1.0 / config.rate_hz:g} s"
            )
        super().__init__(rig, tracker, controller, model, reference, config, clock, log)  # type: ignore[arg-type]
        self.ctrl2d = controller
        self._frame: CurvatureFrame | None = None

    def _reset_controller(self) -> None:
        self.ctrl2d.reset(LinePath(self.reference, self.config.gamma))
        self._frame = None

    def retarget(self, t: float, target: float) -> float:
        """As :meth:`RigLoop.retarget`; the controller follows the new path from now on."""
        goal = super().retarget(t, target)
        self.ctrl2d.follow(LinePath(self.reference, self.config.gamma))
        return goal

    def _track(self, cyc: _Cycle, frame: tuple[float, Image]) -> None:
        super()._track(cyc, frame)
        res = cyc.track
        if res is not None and res.valid:
            u = res.alpha * np.array([np.cos(res.gamma), np.sin(res.gamma)])
            self._frame = CurvatureFrame(min(frame[0], cyc.t), u)

    def _cycle(self, cyc: _Cycle) -> None:
        est = self._predict(cyc)
        self._stage = "controller"
        cmd = self.ctrl2d.update(cyc.t, self._frame)
        self._frame = None
        cyc.v = float(self.e @ cmd.v)
        cyc.tensions = np.asarray(cmd.tensions, dtype=float)
        if cmd.mpc is not None:
            cyc.solve_s = float(getattr(cmd.mpc, "solve_time_s", NAN))
            cyc.qp_ok = bool(getattr(cmd.mpc, "ok", True))
            cyc.flags |= rig_log.FLAG_OUTER
        if est.holding:
            cyc.flags |= rig_log.FLAG_HOLD
            cyc.targets = self._targets.copy()
        else:
            cyc.targets = np.asarray(cmd.travel, dtype=float) * self.config.stepper.steps_per_metre
        self._supervise(cyc, est, cyc.v, cyc.tensions)
