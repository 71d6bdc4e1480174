"""Host-side targets: the host runs the controller and sends the motor targets.

:class:`HostCommander` is the :class:`~.loop_types.Commander` of :class:`~.loop.RigLoop` when
the controller (:class:`~softwrist.control.command.Controller2D`, the one contract; the
paper's planar ID-MPC through :class:`~softwrist.control.planar_adapter.PlanarAdapter`) runs
on the host: each cycle it is stepped with the newest valid frame, its tendon travel becomes
the motor targets ``travel_i * steps_per_metre`` (held while the marker is lost), and after the
supervisor's checks the loop sends them with
:meth:`~.serial_link.SerialLink.send_targets`. A rig that can (``shape_travel``: the virtual
board) shapes the motion to each target on its own clock against the design's fast mode
(:mod:`.shaper`, ``docs/timing.md``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from softwrist.control.command import Controller2D, Frame
from softwrist.control.health import Fault
from softwrist.control.paths import LinePath
from softwrist.control.reference import Reference
from softwrist.errors import ConfigError
from softwrist.hardware.loop_types import Cycle, LoopStop
from softwrist.hardware.shaper import design_shaper
from softwrist.io import rig_log

if TYPE_CHECKING:
    from softwrist.hardware.loop import RigLoop

__all__ = ["HostCommander"]


class HostCommander:
    """The host's controller commands the motors (module docstring).

    Parameters
    ----------
    controller : Controller2D
        Stepped every cycle; its ``Ts`` [s] must be the loop period ``1 / rate_hz``.
    rate_hz : float
        The loop's rate [Hz].
    """

    def __init__(self, controller: Controller2D, rate_hz: float) -> None:
        if abs(controller.Ts * rate_hz - 1.0) > 1e-9:
            raise ConfigError(
                f"controller period {controller.Ts:g} s is not the loop period {1.0 / rate_hz:g} s"
            )
        self.ctrl = controller

    def reset(self, loop: RigLoop) -> None:
        """The controller starts on the reference's path, or on the loop's live path
        (``loop.live``, ``hardware/live_sources.py``)."""
        self.ctrl.reset(loop.live if loop.live is not None else
                        LinePath(loop.reference, loop.config.gamma))  # fmt: skip

    def start(self, loop: RigLoop) -> str:
        """The host already commands the motors; a board that can is told to shape their
        motion against the design's fast mode (:func:`~.shaper.design_shaper`), and the design
        leads its travel by the shaper's mean delay (``set_board_delay``)."""
        shaper = design_shaper(self.ctrl)
        shape = getattr(loop.rig, "shape_travel", None)
        lead = getattr(self.ctrl, "set_board_delay", None)
        if lead is not None:
            lead(0.0)
        if shaper is None or shape is None or lead is None:
            return ""
        text = str(shape(shaper))
        lead(shaper.centroid)  # the design leads its travel by the shaper's mean delay
        return text

    def command(self, loop: RigLoop, cyc: Cycle, frame: Frame | None) -> None:
        """Step the controller; its travel becomes the targets, held while the marker is lost."""
        assert cyc.est is not None
        if cyc.est.holding:  # marker lost: the motors and the controller wait (docs/timing.md)
            cyc.flags |= rig_log.FLAG_HOLD
            cyc.targets = loop._targets.copy()
            cyc.tensions = loop._tensions
            return
        loop._stage = "controller"
        cmd = self.ctrl.update(cyc.t, frame)
        health = getattr(self.ctrl, "health", None)  # a design's gates (docs/health.md)
        if health is not None and Fault.OUTPUT_NONFINITE in health.step:
            raise LoopStop(f"non-finite value in the controller ({health.last_message})")
        cyc.v = float(loop.e @ cmd.v)
        cyc.tensions = np.asarray(cmd.tensions, dtype=float)
        if cmd.mpc is not None:
            cyc.solve_s, cyc.qp_ok = float(cmd.mpc.solve_time_s), bool(cmd.mpc.ok)
            cyc.flags |= rig_log.FLAG_OUTER
        cyc.targets = np.asarray(cmd.travel, dtype=float) * loop.config.stepper.steps_per_metre

    def send(self, loop: RigLoop, cyc: Cycle) -> None:
        """The checked targets go out."""
        assert cyc.targets is not None
        loop._send(cyc, cyc.targets)

    def follow(self, loop: RigLoop, reference: Reference) -> None:
        """The controller follows the new reference."""
        self.ctrl.follow(LinePath(reference, loop.config.gamma))

    def host_targets(self, loop: RigLoop) -> None:
        """Nothing to do: the device already follows the host's targets."""
