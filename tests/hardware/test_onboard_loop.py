"""The on-board loop end to end on the virtual rig: the emulated board runs the exported library,
the host only tracks the rendered marker; the safe stop on faults; ``softwrist run --onboard``.

Truth: the simulated wrist's state (not what the board or the tracker report). Real time (the
board keeps its own clock), so bounds are generous: the machine is shared (at a load of 15 on
2 cores the host ran 50 of its 300 cycles and rendered 14 frames, and the wrist still settled
within 0.02 rad).
"""

from __future__ import annotations

import math
import os
import signal
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from test_faults import BrokenDiskWriter, FullDiskWriter, assert_log_error_stop

from softwrist.cli.main import main
from softwrist.control.reference import Reference
from softwrist.hardware.camera_model import (
    default_base_path,
    default_camera_path,
    default_marker_path,
    load_calibration,
    load_marker_config,
    load_transform,
)
from softwrist.hardware.codec import StatusFlag
from softwrist.hardware.emulated_controller import BoardController, board_controller
from softwrist.hardware.emulator import EmulatorConfig, Faults
from softwrist.hardware.loop import LoopConfig, RealTimeClock, RigLoop, RunOutcome
from softwrist.hardware.onboard import OnboardCommander
from softwrist.hardware.onboard_virtual import OnboardVirtualRig
from softwrist.hardware.safety import SafetyLimits, stop_signals
from softwrist.hardware.serial_link import LinkConfig
from softwrist.hardware.tracking import ArcTracker, TrackerConfig
from softwrist.hardware.virtual import VirtualCamera, VirtualPlant
from softwrist.io import rig_log
from softwrist.io.config import load_wrist
from softwrist.io.logs import read_columns
from softwrist.io.rig_log import RigLogWriter, read_rig_log, read_rig_log_events
from softwrist.model.actuation import StepperConfig, TendonSpringConfig

MODEL = load_wrist()
GAMMA = 0.0
TARGET = math.radians(30.0)


@pytest.fixture(scope="module")
def board() -> BoardController:
    return board_controller(MODEL, GAMMA)


def run_onboard(
    tmp_path: Path,
    board: BoardController,
    *,
    duration: float = 3.0,
    occlusions: tuple[tuple[float, float], ...] = (),
    unplug_at: float | None = None,
    lost_marker_s: float = 1.5,
    fault: tuple[float, Callable[[OnboardVirtualRig, RigLoop], None]] | None = None,
    watchdog_s: float = 5.0,
    faults: Faults | None = None,
    after: Callable[[OnboardVirtualRig], None] | None = None,
    writer: Callable[..., RigLogWriter] = RigLogWriter,
) -> tuple[RunOutcome, OnboardVirtualRig, Path]:
    """A run on the virtual rig; ``fault = (t, inject)`` calls ``inject(rig, loop)`` once, in
    the first cycle at or after t [s] (before the rig advances); ``after(rig)`` is called
    after the run, with the emulator still running; ``writer(path, labels, meta)`` makes the
    log."""
    cfg = LoopConfig(rate_hz=100.0, duration_s=duration, gamma=GAMMA,
                     limits=SafetyLimits(lost_marker_timeout_s=lost_marker_s))  # fmt: skip
    plant = VirtualPlant(MODEL, StepperConfig(), TendonSpringConfig())
    calib, base = load_calibration(default_camera_path()), load_transform(default_base_path())
    cam = VirtualCamera(calib, base, load_marker_config(default_marker_path()),
                        occlusions=occlusions)  # fmt: skip
    tracker = ArcTracker(calib, base, cam.marker, TrackerConfig(length=MODEL.length))
    # retries within 1 s: a loaded machine can hold the emulator's thread for more than 0.25 s
    link = LinkConfig(reply_timeout_s=0.02, retries=50, retry_budget_s=1.0)
    # a board watchdog of 5 s: on a loaded machine the host can stall for more than 0.5 s, and
    # these tests are about the loop, not the watchdog (test_faults.py tests that)
    emulator = EmulatorConfig(stepper=plant.stepper, boot_delay_s=0.05, watchdog_s=watchdog_s)
    rig = OnboardVirtualRig(plant, cam, np.random.default_rng(5), realtime=True,
                            link_config=link, emulator_config=emulator, faults=faults,
                            controller=board)  # fmt: skip
    ref = Reference(start=0.0, target=TARGET, t0=0.4, duration=1.2)
    path = tmp_path / "onboard.csv"
    with rig:
        log = writer(path, MODEL.tendons.labels, {"design": "paper (on-board)"})
        loop = RigLoop(rig, tracker, OnboardCommander(rig.link), MODEL, ref, cfg, RealTimeClock(),
                       log)  # fmt: skip
        if unplug_at is not None:
            fault = (unplug_at, lambda r, _: r.emulator.unplug())
        if fault is not None:
            hook, (t_fault, inject), done = rig.advance, fault, []

            def advance(t: float) -> None:
                if t >= t_fault and not done:
                    done.append(t)
                    inject(rig, loop)
                hook(t)

            rig.advance = advance  # type: ignore[method-assign]
        outcome = loop.run()
        log.close()
        if after is not None:
            after(rig)
    return outcome, rig, path


def device_enabled(rig: OnboardVirtualRig) -> bool:
    """The drivers' state on the board's side (the emulator's own flags)."""
    return bool(rig.emulator.status().flags & StatusFlag.ENABLED)


def assert_safe_stop(outcome: RunOutcome, rig: OnboardVirtualRig, path: Path, cause: str) -> None:
    """Ramped, disable confirmed, the board's drivers off; the log's stop rows name the cause."""
    assert cause in outcome.reason, outcome.reason
    assert outcome.ramped and outcome.disabled, outcome.stop_problem
    assert not device_enabled(rig) and not rig.plant.enabled
    stops = [e for e in read_rig_log_events(path) if e[1] & rig_log.FLAG_STOPPING]
    assert stops[0][2] == f"safe stop: {outcome.reason}"
    assert stops[-1][2] == "motors disabled: confirmed by the device"
    ramp = read_rig_log(path, include_stop=True)
    n_ramp = round(SafetyLimits().ramp_s * 100.0)
    assert ramp.t.size - read_rig_log(path).t.size == n_ramp + 1  # the ramp rows, the disable


def test_the_board_moves_the_wrist_to_the_target(tmp_path: Path, board: BoardController) -> None:
    outcome, rig, path = run_onboard(tmp_path, board, duration=5.0)
    assert outcome.completed, outcome.reason
    assert outcome.disabled and outcome.ramped
    assert outcome.valid_frames >= 5  # 30 Hz for 4 s; a loaded machine renders far fewer
    log = read_columns(path)
    t, alpha = log["t"], log["alpha"]
    # the move ends at 1.6 s; the last 0.8 s of the run, 2.6 s later (on a loaded machine the
    # board's thread loses ticks and the wrist settles later than the 0.3 s it takes when idle)
    settled = (t > 4.2) & (t < 5.0)
    print(f"alpha 4.2-5 s: {alpha[settled].min():.4f}..{alpha[settled].max():.4f} rad")
    assert settled.any()
    assert np.all(np.abs(alpha[settled] - TARGET) < 0.05)  # the true wrist, not an estimate
    targets = log["motor_F1_target"]
    assert np.max(np.abs(targets[np.isfinite(targets)])) > 200
    assert any("safe stop: completed" in e for _, _, e in read_rig_log_events(path))
    assert not rig.plant.enabled  # the disable reached the drivers


def test_a_lost_marker_ends_in_the_safe_stop(tmp_path: Path, board: BoardController) -> None:
    outcome, rig, path = run_onboard(tmp_path, board, occlusions=((0.0, 9.0),), lost_marker_s=0.5)
    assert_safe_stop(outcome, rig, path, "marker lost")
    # no frame ever: the first cycle past 0.5 s stops (its scheduled time, not the wall clock,
    # which a loaded machine makes late)
    t = read_rig_log(path).t
    assert t[-1] > 0.5 and np.all(t[:-1] <= 0.5), t[-3:]
    assert outcome.t_stop >= t[-1]


def test_an_unplug_leaves_the_board_to_its_watchdog(tmp_path: Path, board: BoardController) -> None:
    outcome, rig, _ = run_onboard(tmp_path, board, duration=3.0, unplug_at=1.0)
    assert outcome.reason.startswith("device error")
    assert outcome.watchdog_relied_on
    assert not rig.plant.enabled  # the tap saw the board go: the tendons are slack


def test_the_boards_emergency_stop_ends_in_the_safe_stop(
    tmp_path: Path, board: BoardController
) -> None:
    estop = (1.0, lambda r, _: r.emulator.press_estop())
    outcome, rig, path = run_onboard(tmp_path, board, fault=estop)
    # the board reports it in the next $O (after a $G), or refuses the next $C, whose status
    # the loop then reads: either way the cause is the latched emergency stop
    assert_safe_stop(outcome, rig, path, "device emergency stop latched")
    assert rig.emulator.status().flags & StatusFlag.ESTOP  # latched through the disable


def test_a_frame_stream_that_stops_ends_in_the_safe_stop(
    tmp_path: Path, board: BoardController
) -> None:
    def camera_stops(rig: OnboardVirtualRig, _: RigLoop) -> None:
        rig.frame = lambda t: None  # type: ignore[method-assign]

    outcome, rig, path = run_onboard(tmp_path, board, fault=(1.0, camera_stops), lost_marker_s=1.0)
    assert_safe_stop(outcome, rig, path, "marker")
    assert outcome.t_stop > 1.0  # no frame since 1 s (before it, the age is at most t < 1 s)


def test_an_exception_in_the_tracker_ends_in_the_safe_stop(
    tmp_path: Path, board: BoardController
) -> None:
    def tracker_fails(_: OnboardVirtualRig, loop: RigLoop) -> None:
        def update(image: object, t: float) -> object:
            raise RuntimeError("tracker went wrong")

        loop.tracker.update = update  # type: ignore[method-assign,assignment]

    # frames at 30 Hz: one arrives within a second, even on a loaded machine
    outcome, rig, path = run_onboard(tmp_path, board, fault=(1.0, tracker_fails), duration=4.0)
    assert_safe_stop(outcome, rig, path, "tracker failed: RuntimeError: tracker went wrong")


def test_ctrl_c_mid_run_and_again_in_the_disable_end_disabled(
    tmp_path: Path, board: BoardController
) -> None:
    def ctrl_c(rig: OnboardVirtualRig, _: RigLoop) -> None:
        disable, calls = rig.link.disable, []

        def interrupted_once() -> object:
            calls.append(1)
            if len(calls) == 1:
                raise KeyboardInterrupt
            return disable()

        rig.link.disable = interrupted_once  # type: ignore[method-assign,assignment]
        raise KeyboardInterrupt

    outcome, rig, path = run_onboard(tmp_path, board, fault=(1.0, ctrl_c))
    assert outcome.interrupted_by == signal.SIGINT
    assert_safe_stop(outcome, rig, path, "interrupted (Ctrl-C)")


def test_a_stalled_board_is_left_to_its_watchdog_which_disables(
    tmp_path: Path, board: BoardController
) -> None:
    faults, stalled_at, watchdog_s = Faults(), [], 2.0
    tripped: list[bool] = []

    def stall(_: OnboardVirtualRig, __: RigLoop) -> None:
        faults.stalled = True
        stalled_at.append(time.monotonic())

    def wait_for_the_watchdog(rig: OnboardVirtualRig) -> None:
        deadline = stalled_at[0] + watchdog_s + 5.0  # the board's watchdog, not the host
        while not rig.emulator.status().flags & StatusFlag.WATCHDOG:
            if time.monotonic() > deadline:
                break
            time.sleep(0.01)
        tripped.append(not device_enabled(rig))

    # a watchdog of 2 s: shorter than the test's default, longer than a host stall under load
    outcome, _, path = run_onboard(tmp_path, board, fault=(0.5, stall), faults=faults,
                                   watchdog_s=watchdog_s, after=wait_for_the_watchdog)  # fmt: skip
    assert "no reply" in outcome.reason, outcome.reason
    assert outcome.watchdog_relied_on and not outcome.ramped
    assert "the ramp failed" in outcome.stop_problem
    stops = [e for e in read_rig_log_events(path) if e[1] & rig_log.FLAG_STOPPING]
    assert stops[0][2] == f"safe stop: {outcome.reason}"
    assert "device watchdog is relied on" in stops[-1][2]
    assert tripped == [True]


def test_the_cli_refuses_onboard_with_fast(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--virtual", "--onboard", "--fast", "--log", "x.csv"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--onboard" in err[0] and "--fast" in err[0]


def test_a_full_disk_ends_in_the_safe_stop_with_the_reserve(
    tmp_path: Path, board: BoardController
) -> None:
    """The same safe stop as the host's: the reserve takes the stop's rows."""
    made: list[FullDiskWriter] = []

    def writer(path: Path, labels: object, meta: object) -> RigLogWriter:
        made.append(FullDiskWriter(path, labels, meta, room=40_000, reserve_bytes=32768))
        return made[-1]

    outcome, rig, path = run_onboard(tmp_path, board, duration=20.0, writer=writer)
    assert outcome.reason == "log write failed: [Errno 28] No space left on device"
    assert outcome.log_error == outcome.reason and not outcome.warnings
    assert_safe_stop(outcome, rig, path, "No space left")
    assert read_rig_log(path).t[-1] < 19.0  # stopped when the disk filled, not at the end
    assert not list(tmp_path.glob("*.reserve"))


def test_a_log_write_error_ends_in_the_safe_stop(tmp_path: Path, board: BoardController) -> None:
    made: list[BrokenDiskWriter] = []

    def writer(path: Path, labels: object, meta: object) -> RigLogWriter:
        made.append(BrokenDiskWriter(path, labels, meta, after=120))
        return made[-1]

    outcome, rig, path = run_onboard(tmp_path, board, duration=20.0, writer=writer)
    assert_log_error_stop(outcome, made[0], path)
    assert not device_enabled(rig) and not rig.plant.enabled


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_a_signal_ends_in_the_safe_stop(
    tmp_path: Path, board: BoardController, sig: signal.Signals
) -> None:
    def send(_: OnboardVirtualRig, __: RigLoop) -> None:
        os.kill(os.getpid(), sig)

    with stop_signals():
        outcome, rig, path = run_onboard(tmp_path, board, fault=(1.0, send))
    assert outcome.interrupted_by == sig
    assert_safe_stop(outcome, rig, path, f"interrupted ({sig.name})")
