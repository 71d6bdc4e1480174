"""The rig loop on the virtual rig (emulator + simulated wrist + rendered frames), with faults."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from softwrist.cli.run_controllers import make_controller
from softwrist.control.reference import Reference
from softwrist.control.robust import RobustController
from softwrist.hardware.camera_model import (
    default_base_path,
    default_camera_path,
    default_marker_path,
    load_calibration,
    load_marker_config,
    load_transform,
)
from softwrist.hardware.codec import StatusFlag
from softwrist.hardware.emulator import EmulatorConfig, Faults
from softwrist.hardware.host_commander import HostCommander
from softwrist.hardware.loop import (
    Clock,
    LoopConfig,
    RealTimeClock,
    RigLoop,
    RunOutcome,
    SimulatedClock,
)
from softwrist.hardware.safety import SafetyLimits
from softwrist.hardware.serial_link import LinkConfig
from softwrist.hardware.tracking import ArcTracker
from softwrist.hardware.virtual import VirtualCamera, VirtualPlant, VirtualRig
from softwrist.io import rig_log
from softwrist.io.config import load_wrist
from softwrist.io.logs import read_columns
from softwrist.io.rig_log import RigLogWriter, read_rig_log
from softwrist.model.actuation import StepperConfig, TendonSpringConfig
from softwrist.simulation.metrics import compute_metrics

MODEL = load_wrist()
CALIB = load_calibration(default_camera_path())
BASE = load_transform(default_base_path())
MARKER = load_marker_config(default_marker_path())
LINK = LinkConfig(reply_timeout_s=0.05, retries=3)
# In simulated time a slow wall-clock moment of a shared machine is no device failure (as in
# ``softwrist run --fast``): only a device that stopped answering should end the run.
LINK_SIMULATED = LinkConfig(reply_timeout_s=0.5, retries=3)


@pytest.fixture
def rigs() -> Iterator[list[VirtualRig]]:
    made: list[VirtualRig] = []
    yield made
    for rig in made:
        rig.close()


def run_virtual(
    tmp_path: Path,
    made: list[VirtualRig],
    *,
    duration: float = 2.5,
    target_deg: float = 35.0,
    clock: Clock | None = None,
    faults: Faults | None = None,
    occlusions: tuple[tuple[float, float], ...] = (),
    limits: SafetyLimits | None = None,
    link: LinkConfig | None = None,
    setup: object = None,
    controller: str = "paper",
    emulator: EmulatorConfig | None = None,
) -> tuple[RunOutcome, VirtualRig, Path]:
    clock = clock if clock is not None else SimulatedClock()
    stepper, spring = StepperConfig(), TendonSpringConfig()
    plant = VirtualPlant(MODEL, stepper, spring)
    camera = VirtualCamera(CALIB, BASE, MARKER, occlusions=occlusions)
    rig = VirtualRig(plant, camera, np.random.default_rng(1), realtime=clock.realtime,
                     faults=faults, emulator_config=emulator,
                     link_config=link or (LINK if clock.realtime else LINK_SIMULATED))  # fmt: skip
    made.append(rig.open())
    cfg = LoopConfig(duration_s=duration, limits=limits or SafetyLimits())
    ref = Reference(target=math.radians(target_deg), t0=0.3, duration=1.0)
    path = tmp_path / "log.csv"
    log = RigLogWriter(path, MODEL.tendons.labels, {"gamma": 0.0, "motion_start": 0.3})
    tracker = ArcTracker(CALIB, BASE, MARKER)
    ctrl = make_controller(controller, MODEL, 0.0, stepper=stepper, spring=spring)
    assert isinstance(ctrl, RobustController) is (controller == "robust")
    loop = RigLoop(rig, tracker, HostCommander(ctrl, cfg.rate_hz), MODEL, ref, cfg, clock, log)
    if callable(setup):
        setup(loop, rig)
    try:
        outcome = loop.run()
    finally:
        log.close()
    return outcome, rig, path


def test_virtual_35_degree_move_tracks_and_logs(tmp_path: Path, rigs: list[VirtualRig]) -> None:
    outcome, rig, path = run_virtual(tmp_path, rigs)
    assert outcome.completed and outcome.disabled
    m = compute_metrics(read_rig_log(path))
    assert m.rmse_rad < 0.03
    assert m.settling_time_s is not None and m.settling_time_s < 1.6
    assert m.steady_state_error_rad < 0.01
    assert outcome.valid_frames >= 70 and outcome.timing.cycles == outcome.cycles
    assert not rig.emulator.status().flags & StatusFlag.ENABLED  # disabled at the end
    assert "deadline misses" in outcome.timing.table()


def test_unplug_mid_run_stops_within_100_ms_and_keeps_the_log(
    tmp_path: Path, rigs: list[VirtualRig]
) -> None:
    def setup(loop: RigLoop, rig: VirtualRig) -> None:
        threading.Timer(0.6, rig.emulator.unplug).start()

    outcome, rig, path = run_virtual(tmp_path, rigs, clock=RealTimeClock(), duration=2.0,
                                     setup=setup)  # fmt: skip
    assert outcome.reason.startswith("device error")
    assert rig.emulator.unplugged_at is not None
    assert outcome.stop_monotonic - rig.emulator.unplugged_at < 0.1
    assert not outcome.disabled  # nothing to disable: the board is gone
    text = path.read_text()
    assert text.endswith("\n")
    cols = read_columns(path)
    assert 0.45 < cols["t"][-1] <= outcome.t_stop + 0.02
    assert np.all(np.diff(cols["t"]) > 0)


def test_garbage_and_dropped_bytes_are_rejected_counted_and_the_loop_goes_on(
    tmp_path: Path, rigs: list[VirtualRig]
) -> None:
    faults = Faults(drop_probability=0.0005, garbage_probability=0.002)
    outcome, _, path = run_virtual(tmp_path, rigs, duration=1.0, faults=faults)
    assert outcome.completed
    assert outcome.link is not None
    counted = outcome.link.rejected_frames + outcome.link.garbage_bytes
    assert counted > 0
    assert read_columns(path)["rx_errors"].max() > 0  # the device counted ours too


def test_occluded_marker_is_held_then_safe_stopped(tmp_path: Path, rigs: list[VirtualRig]) -> None:
    limits = SafetyLimits(lost_marker_timeout_s=0.5)
    outcome, _, path = run_virtual(tmp_path, rigs, duration=3.0, occlusions=((1.5, 2.5),),
                                   limits=limits)  # fmt: skip
    assert outcome.reason.startswith("marker lost")
    assert 1.96 <= outcome.t_stop <= 2.1  # 0.5 s after the last valid frame (1.467 s)
    c = read_columns(path)
    flags = c["flags"].astype(int)
    lost = (c["t"] > 1.52) & (c["t"] < outcome.t_stop) & (flags & rig_log.FLAG_FRAME != 0)
    assert lost.sum() >= 10 and not np.any(flags[lost] & rig_log.FLAG_VALID)
    held = (flags & rig_log.FLAG_HOLD != 0) & (flags & rig_log.FLAG_STOPPING == 0)
    assert held.sum() >= 35
    targets = c["motor_F5_target"][held]
    assert np.ptp(targets) <= 1.0  # the motors stay where they were
    assert outcome.disabled


def test_robust_loop_holds_through_an_occlusion_then_safe_stops(
    tmp_path: Path, rigs: list[VirtualRig]
) -> None:
    limits = SafetyLimits(lost_marker_timeout_s=0.5)
    outcome, _, path = run_virtual(tmp_path, rigs, duration=3.0, occlusions=((1.5, 2.5),),
                                   limits=limits, controller="robust")  # fmt: skip
    assert outcome.reason.startswith("marker lost") and outcome.disabled
    assert 1.96 <= outcome.t_stop <= 2.1
    c = read_columns(path)
    flags = c["flags"].astype(int)
    held = (flags & rig_log.FLAG_HOLD != 0) & (flags & rig_log.FLAG_STOPPING == 0)
    assert held.sum() >= 35 and np.ptp(c["motor_F5_target"][held]) <= 1.0
    before = (c["t"] > 1.2) & (c["t"] < 1.45)  # tracking well before the marker was lost
    assert np.max(np.abs(c["alpha_ref"][before] - c["alpha"][before])) < 0.02


@pytest.mark.parametrize("controller", ["robust", "paper"])
def test_a_reference_received_mid_run_is_followed(
    tmp_path: Path, rigs: list[VirtualRig], controller: str
) -> None:
    """What the ROS bridge does with ~/alpha_ref: a new target at t = 2 s, from the bend."""

    def setup(loop: RigLoop, rig: VirtualRig) -> None:
        def hook(lp: RigLoop, t: float) -> None:
            if abs(t - 2.0) < 0.5 * lp.dt:
                assert lp.retarget(t, 0.2) == 0.2

        loop.on_cycle = hook

    outcome, _, path = run_virtual(tmp_path, rigs, duration=4.5, setup=setup,
                                   controller=controller)  # fmt: skip
    assert outcome.completed
    c = read_columns(path)
    run = (c["flags"].astype(int) & rig_log.FLAG_STOPPING) == 0  # before the safe stop's ramp
    assert np.isclose(c["alpha_ref"][run][-1], 0.2)
    held = (c["t"] > 1.5) & (c["t"] < 2.0)  # the first move had ended
    assert np.all(np.abs(c["alpha_ref"][held] - math.radians(35.0)) < 1e-9)
    assert abs(c["alpha"][run][-1] - 0.2) < 0.01
    rows = path.read_text().splitlines()
    assert sum("retarget 0.200000 rad" in r for r in rows) == 1


def test_short_occlusion_is_held_and_the_run_goes_on(
    tmp_path: Path, rigs: list[VirtualRig]
) -> None:
    limits = SafetyLimits(lost_marker_timeout_s=1.0)
    outcome, _, path = run_virtual(tmp_path, rigs, duration=2.0, occlusions=((1.5, 1.9),),
                                   limits=limits)  # fmt: skip
    assert outcome.completed
    m = compute_metrics(read_rig_log(path))
    assert m.steady_state_error_rad < 0.02


def test_stalled_device_is_detected_as_a_timeout(tmp_path: Path, rigs: list[VirtualRig]) -> None:
    faults = Faults()
    link = LinkConfig(reply_timeout_s=0.05, write_timeout_s=0.2, retries=1)

    def setup(loop: RigLoop, rig: VirtualRig) -> None:
        def hook(lp: RigLoop, t: float) -> None:
            faults.stalled = t >= 0.5

        loop.on_cycle = hook

    t0 = time.monotonic()
    outcome, _, path = run_virtual(tmp_path, rigs, duration=2.0, faults=faults, link=link,
                                   setup=setup)  # fmt: skip
    assert outcome.reason.startswith("device error")
    assert "no reply" in outcome.reason or "timed out" in outcome.reason
    assert 0.5 <= outcome.t_stop <= 0.52
    assert not outcome.disabled
    assert time.monotonic() - t0 < 20
    assert read_columns(path)["t"][-1] >= 0.49


def test_ctrl_c_ramps_to_pretension_and_disables(tmp_path: Path, rigs: list[VirtualRig]) -> None:
    def setup(loop: RigLoop, rig: VirtualRig) -> None:
        def hook(lp: RigLoop, t: float) -> None:
            if abs(t - 1.0) < 1e-9:
                raise KeyboardInterrupt

        loop.on_cycle = hook

    outcome, rig, path = run_virtual(tmp_path, rigs, setup=setup, duration=1.5)
    assert outcome.reason.startswith("interrupted") and outcome.disabled
    c = read_columns(path)
    stopping = c["flags"].astype(int) & rig_log.FLAG_STOPPING != 0
    assert (stopping & np.isfinite(c["motor_F1_target"])).sum() == 20  # the ramp: 0.2 s at 100 Hz
    assert "safe stop: interrupted" in path.read_text()
    assert path.read_text().splitlines()[-1].endswith("motors disabled: confirmed by the device")
    assert not rig.emulator.status().flags & StatusFlag.ENABLED


def test_nan_in_the_controller_stops_safely(tmp_path: Path, rigs: list[VirtualRig]) -> None:
    def setup(loop: RigLoop, rig: VirtualRig) -> None:
        real = loop.commander.ctrl.ctrl.tensions  # the ID-MPC inside the planar adapter

        def bad(alpha: float, alpha_dot: float, tau: float):  # type: ignore[no-untyped-def]
            out = real(alpha, alpha_dot, tau)
            if loop.clock.now() >= 0.8:
                out.tensions[1] = math.nan
            return out

        loop.commander.ctrl.ctrl.tensions = bad  # type: ignore[method-assign]

    outcome, _, _ = run_virtual(tmp_path, rigs, setup=setup, duration=1.5)
    assert outcome.reason.startswith("non-finite") and outcome.disabled
    assert abs(outcome.t_stop - 0.8) < 0.011


def test_target_beyond_the_bending_limit_is_held_inside_it(
    tmp_path: Path, rigs: list[VirtualRig]
) -> None:
    outcome, _, path = run_virtual(tmp_path, rigs, target_deg=60.0, duration=2.0)
    alpha = read_rig_log(path).alpha
    assert outcome.completed, outcome.reason
    assert np.nanmax(alpha) < math.pi / 4
    assert alpha[-1] > math.pi / 4 - 0.06


def test_a_reference_beyond_the_limit_received_mid_run_is_clamped_and_the_run_exits_1(
    tmp_path: Path, rigs: list[VirtualRig]
) -> None:
    """A ~/alpha_ref beyond the bending limit: the move goes to the limit less the margin, the
    outcome carries the warning, and ``softwrist run`` ends with exit status 1 for it."""
    from softwrist.cli.run_report import final_status
    from softwrist.hardware.loop import POSE_MARGIN

    bound = SafetyLimits().alpha_max - POSE_MARGIN
    used: list[float] = []

    def setup(loop: RigLoop, rig: VirtualRig) -> None:
        def hook(lp: RigLoop, t: float) -> None:
            if abs(t - 1.5) < 0.5 * lp.dt:
                used.append(lp.retarget(t, 1.2))

        loop.on_cycle = hook

    outcome, _, path = run_virtual(tmp_path, rigs, duration=3.0, setup=setup)
    assert used == [pytest.approx(bound, abs=1e-12)]
    assert outcome.completed and len(outcome.warnings) == 1
    assert "beyond the bending limit" in outcome.warnings[0]
    assert final_status(outcome, "") == 1
    c = read_columns(path)
    run = (c["flags"].astype(int) & rig_log.FLAG_STOPPING) == 0
    assert np.isclose(c["alpha_ref"][run][-1], bound)
    assert np.all(c["alpha_ref"][run] <= bound + 1e-12)
