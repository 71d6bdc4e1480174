"""The virtual rig driven by live commands, for the live-source tests (``test_live_sources`` and
the ROS ones): imported by name, the test folder being on the path."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from softwrist.cli.run_controllers import make_controller
from softwrist.control.live_command import LiveCommands, shaped_commands
from softwrist.control.reference import Reference
from softwrist.hardware.camera_model import (
    default_base_path,
    default_camera_path,
    default_marker_path,
    load_calibration,
    load_marker_config,
    load_transform,
)
from softwrist.hardware.host_commander import HostCommander
from softwrist.hardware.live_sources import LiveDrive, live_result
from softwrist.hardware.loop import (
    POSE_MARGIN,
    Clock,
    LoopConfig,
    RigLoop,
    RunOutcome,
    SimulatedClock,
)
from softwrist.hardware.safety import SafetyLimits
from softwrist.hardware.serial_link import LinkConfig
from softwrist.hardware.tracking import ArcTracker
from softwrist.hardware.virtual import VirtualCamera, VirtualPlant, VirtualRig
from softwrist.io.config import load_wrist
from softwrist.io.rig_log import RigLogWriter, read_rig_log
from softwrist.model.actuation import StepperConfig, TendonSpringConfig
from softwrist.simulation.results import SimResult

#: The loop's bending limit less its pose margin [rad]: where a live path stops.
BEND_MAX = math.pi / 4 - POSE_MARGIN


def shaped_path() -> LiveCommands:
    """The live path ``softwrist run --live`` makes on the virtual rig at its defaults: target
    poses through the shaper of the default wrist, motors and tendons (the ones :func:`live_run`
    simulates)."""
    return shaped_commands(load_wrist(), StepperConfig(), TendonSpringConfig(), BEND_MAX)


class GatedClock(SimulatedClock):
    """Simulated time that waits for the live sources: each :meth:`sleep_until` moves to its
    deadline, then calls ``gate(t)`` (a scripted front-end sends what is due by ``t`` and
    waits, in wall time, until the host has it), so that every command arrives at the first
    cycle at or after its time whatever the machine's load."""

    def __init__(self, gate: Callable[[float], None]) -> None:
        super().__init__()
        self.gate = gate

    def sleep_until(self, t: float) -> None:
        super().sleep_until(t)
        self.gate(self.t)


def live_run(
    tmp_path: Path, drive: LiveDrive, duration: float, clock: Clock | None = None,
    design: str = "robust", before: Callable[[RigLoop], None] | None = None,
    limits: SafetyLimits | None = None,
) -> tuple[RunOutcome, SimResult, RigLoop]:  # fmt: skip
    """The robust design on the virtual rig (CC wrist, steppers, rendered frames, simulated
    time) following ``drive``'s live path for ``duration`` [s]; the outcome, the log read back
    with the live path as its reference (:func:`live_result`) and the loop."""
    model = load_wrist()
    calib, base = load_calibration(default_camera_path()), load_transform(default_base_path())
    marker = load_marker_config(default_marker_path())
    stepper, spring = StepperConfig(), TendonSpringConfig()
    plant = VirtualPlant(model, stepper, spring)
    clock = clock if clock is not None else SimulatedClock()
    rig = VirtualRig(plant, VirtualCamera(calib, base, marker), np.random.default_rng(1),
                     link_config=LinkConfig(reply_timeout_s=0.5, retries=3))  # fmt: skip
    cfg = LoopConfig(duration_s=duration, limits=limits or SafetyLimits())
    ctrl = make_controller(design, model, 0.0, stepper=stepper, spring=spring)
    path = tmp_path / "live.csv"
    log = RigLogWriter(path, model.tendons.labels, {"gamma": 0.0, "motion_start": 0.0})
    with rig:
        loop = RigLoop(rig, ArcTracker(calib, base, marker), HostCommander(ctrl, cfg.rate_hz),
                       model, Reference(target=0.0), cfg, clock, log)  # fmt: skip
        if before is not None:
            before(loop)  # e.g. the ROS bridge's attach, whose hook the drive's then follows
        drive.attach(loop)
        try:
            outcome = loop.run()
        finally:
            log.close()
            drive.close()
    return outcome, live_result(read_rig_log(path), drive.path), loop
