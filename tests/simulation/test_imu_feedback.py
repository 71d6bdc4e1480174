"""The design fed by the proprioceptive estimate instead of the camera (docs/imu-feedback.md)."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from softwrist.cli.main import main
from softwrist.control.command import Frame
from softwrist.control.paths import LinePath
from softwrist.control.reference import Reference
from softwrist.errors import ConfigError
from softwrist.model.params import PayloadParams, WristParams
from softwrist.simulation.controllers import make_controller
from softwrist.simulation.engines import choose_engine
from softwrist.simulation.plant import CCPlant, Drive
from softwrist.simulation.results import SimResult
from softwrist.simulation.rig import RigSettings, feedback_sensor, rig_preset
from softwrist.simulation.rig_loop import simulate_rig
from softwrist.simulation.scenarios import SensorSettings
from softwrist.simulation.sensors import imu_feed
from softwrist.simulation.sensors.config import SensorSet

HAND = WristParams(payload=PayloadParams())
TARGET = math.radians(35.0)
MOVE = Reference(kind="quintic", target=TARGET, duration=1.0)
#: A camera no design could hold the wrist with: half a radian of noise, most frames dropped,
#: and those that arrive a fifth of a second late.
POISONED = SensorSettings(rate_hz=30.0, latency_s=0.2, noise_std=0.5, dropout=0.6, seed=3)


def _run(rig: RigSettings, duration: float) -> SimResult:
    controller = make_controller("robust", HAND, 0.0, rig)
    return simulate_rig(CCPlant(HAND), controller, LinePath(MOVE, 0.0), rig, duration,
                        imus=SensorSet(seed=0), model=HAND)  # fmt: skip


def test_the_camera_never_reaches_the_design_in_imu_mode() -> None:
    """With the IMU feedback, a poisoned camera changes nothing the wrist does (the run is
    identical to the last bit); with the camera feedback the same poisoning changes the run, so
    the comparison can fail. The logged camera angle is still the camera's (ground truth)."""
    good = rig_preset(0)
    bad = replace(good, sensor=POISONED)
    imu_good = _run(replace(good, feedback="imu"), 0.6)
    imu_bad = _run(replace(bad, feedback="imu"), 0.6)
    assert np.array_equal(imu_good.alpha, imu_bad.alpha)
    assert np.array_equal(imu_good.tensions, imu_bad.tensions)
    assert not np.allclose(imu_good.alpha_meas, imu_bad.alpha_meas, equal_nan=True)
    cam_good, cam_bad = _run(good, 0.6), _run(bad, 0.6)
    assert not np.array_equal(cam_good.alpha, cam_bad.alpha)


def test_the_imu_fed_loop_reaches_the_target_within_the_estimators_accuracy(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The 35 degree move on the CC plant with the IMU feedback ends within what the camera-fed
    loop leaves plus three standard deviations of the estimate (the estimator's covariance of u
    at the end): the loop drives the estimate to the target, so the wrist is off it by about
    the estimate's error. The frames the design gets are the estimator's, checked against the
    plant's true bending at their instants."""
    frames: list[tuple[Frame, np.ndarray]] = []
    read = imu_feed.ImuFeedback.read

    def spy(self: imu_feed.ImuFeedback, t: float, drive: Drive) -> tuple:  # type: ignore[type-arg]
        out = read(self, t, drive)
        if out[0] is not None:
            frames.append((out[0], self.feed.plant.state()[:2].copy()))
        return out

    monkeypatch.setattr(imu_feed.ImuFeedback, "read", spy)
    rig = rig_preset(0)
    duration = 2.5
    imu = _run(replace(rig, feedback="imu"), duration)
    camera = _run(rig, duration)
    assert len(frames) == pytest.approx(duration * feedback_sensor(replace(rig, feedback="imu"))
                                        .rate_hz, abs=1)  # type: ignore[operator]  # fmt: skip
    last, _ = frames[-1]
    assert last.cov is not None
    sigma = math.sqrt(float(np.linalg.eigvalsh(last.cov)[-1]))
    end = imu.t >= duration - 0.5
    err_imu = float(np.max(np.abs(imu.alpha[end] - TARGET)))
    err_cam = float(np.max(np.abs(camera.alpha[camera.t >= duration - 0.5] - TARGET)))
    assert err_imu <= err_cam + 3.0 * sigma
    # the estimate is what the design held at the target, and it is the wrist's within 3 sigma
    late = [(f, u) for f, u in frames if f.t_exposure >= duration - 0.5]
    for f, u in late:
        assert f.cov is not None
        s = math.sqrt(float(np.linalg.eigvalsh(f.cov)[-1]))
        assert float(np.linalg.norm(f.u - u)) <= 3.0 * math.sqrt(2.0) * s


def test_the_engine_table_runs_imu_feedback_in_the_python_loop() -> None:
    """The compiled loops have no IMUs: an IMU-fed run takes a Python row of the table."""
    rig = replace(rig_preset(0), feedback="imu")
    engine = choose_engine(CCPlant(HAND), make_controller("robust", HAND, 0.0, rig), rig)
    assert engine.loop == "python"
    assert "imu" in engine.sensors


def test_imu_feedback_refuses_an_ideal_tension_source() -> None:
    """The estimator reads the motors' step counts: no steppers, one line."""
    rig = RigSettings(feedback="imu")
    with pytest.raises(ConfigError, match="step counts"):
        _run(rig, 0.1)


def test_a_rig_names_its_feedback() -> None:
    with pytest.raises(ConfigError, match="rig.feedback"):
        RigSettings(feedback="lidar")


def test_simulate_records_the_feedback_source(tmp_path: Path) -> None:
    """``softwrist simulate --feedback imu`` runs and says so in metrics.json; the default run
    says camera."""
    for source in ("imu", "camera"):
        out = tmp_path / source
        argv = ["simulate", "--preset", "rig", "--payload", "--duration", "0.2", "--no-plots",
                "--feedback", source, "--out", str(out)]  # fmt: skip
        assert main(argv) == 0
        assert json.loads((out / "metrics.json").read_text())["feedback"] == source


def test_on_the_twin_the_imus_are_mujocos_own_sensors(monkeypatch: pytest.MonkeyPatch) -> None:
    """On the twin every IMU sample the estimator gets is read from MuJoCo's gyro and
    accelerometer sensors at the hand and socket sites (one read per controller step), and the
    twin's true signals reach it through the part's error model (measured != true)."""
    pytest.importorskip("mujoco")
    from softwrist.simulation.mjcf import twin_ideal
    from softwrist.simulation.twin import WristTwin

    sensors = SensorSet(seed=0)
    twin = WristTwin(HAND, twin_ideal(), imu=(sensors.hand_offset, sensors.base_offset))
    truths: list[np.ndarray] = []
    measured: list[np.ndarray] = []
    truth = WristTwin.imu_truth
    read = imu_feed.ImuFeedback.read

    def spy_truth(self: WristTwin) -> np.ndarray:
        out = truth(self)
        truths.append(out)
        return out

    def spy_read(self: imu_feed.ImuFeedback, t: float, drive: Drive) -> tuple:  # type: ignore[type-arg]
        out = read(self, t, drive)
        measured.append(out[1])
        return out

    monkeypatch.setattr(WristTwin, "imu_truth", spy_truth)
    monkeypatch.setattr(imu_feed.ImuFeedback, "read", spy_read)
    rig = replace(rig_preset(0), feedback="imu")
    controller = make_controller("robust", HAND, 0.0, rig)
    simulate_rig(twin, controller, LinePath(MOVE, 0.0), rig, 0.1, imus=sensors, model=HAND)
    assert len(truths) == len(measured) == 101  # one sample per 1 ms controller step
    hand_true = np.array([x[0] for x in truths])
    hand_meas = np.array(measured)
    assert not np.array_equal(hand_true, hand_meas)
    # the measurement is the truth within the ICM-42688-P's errors: 0.5 dps (8.7e-3 rad/s) of
    # bias, 1.25 % cross-axis and 0.5 % scale of rates below 2 rad/s, 5 sigma of 1.5e-3 rad/s
    # white noise per sample: below 0.05 rad/s
    assert np.max(np.abs(hand_meas - hand_true)) < 0.05
