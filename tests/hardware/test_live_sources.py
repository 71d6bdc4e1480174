"""Live command sources end to end: an EMG front-end's ``$U`` frames on a real pseudo-terminal,
a recorded command file through ``softwrist run --live file:``, and the Python API drive the
virtual rig through a TAC trial, scored by :func:`score_trial`; a target pose from any of them
goes through the shaper."""

from __future__ import annotations

import binascii
import math
import os
import time
from pathlib import Path

import numpy as np
import pytest
from live_rig import BEND_MAX, GatedClock, live_run, shaped_path

from softwrist.cli.main import main
from softwrist.control.live_command import LiveCommand, LiveCommands
from softwrist.control.target_shaper import TargetShaper, shaper_limits
from softwrist.hardware import codec
from softwrist.hardware.live_sources import (
    FileReplay,
    LiveDrive,
    SerialCommands,
    live_result,
    user_command,
)
from softwrist.hardware.loop import RigLoop
from softwrist.io.command_file import write_command_file
from softwrist.io.config import load_wrist
from softwrist.io.rig_log import read_rig_log
from softwrist.model.actuation import StepperConfig, TendonSpringConfig
from softwrist.simulation.user import MyoelectricUser, TargetTrial, UserSettings, score_trial


def _trial(distance_deg: float, azimuth_deg: float, **kw: float) -> TargetTrial:
    r, phi = math.radians(distance_deg), math.radians(azimuth_deg)
    return TargetTrial((r * math.cos(phi), r * math.sin(phi)), **kw)  # type: ignore[arg-type]


def test_the_user_command_frame_is_crc16_framed_and_only_the_host_takes_it() -> None:
    frame = codec.encode(codec.UserCommand(7, 1, -250000, 610865))
    assert frame == b"$U,7,1,-250000,610865*DF9A\n"  # docs/protocol.md's golden frame
    payload = b"U,7,1,-250000,610865"
    assert frame == b"$" + payload + b"*" + b"%04X\n" % binascii.crc_hqx(payload, 0xFFFF)
    assert codec.Decoder(codec.FRONT_END_TO_HOST).feed(frame) == [codec.UserCommand(7, 1, -250000,
                                                                                     610865)]  # fmt: skip
    device = codec.Decoder(codec.HOST_TO_DEVICE)  # a wrist board drops it, counted
    assert device.feed(frame) == [] and device.rejected_frames == 1
    host = codec.Decoder(codec.DEVICE_TO_HOST)
    assert host.feed(frame) == [] and host.rejected_frames == 1
    for bad in (b"$U,7,2,0,0", b"$U,7,0,4000001,0", b"$U,7,0,0"):  # kind, range, fields
        body = bad[1:]
        framed = bad + b"*%04X\n" % binascii.crc_hqx(body, 0xFFFF)
        assert codec.Decoder(codec.FRONT_END_TO_HOST).feed(framed) == []
    assert user_command(65537, "pose", (0.25, -1e-7)) == codec.UserCommand(1, 0, 250000, 0)
    with pytest.raises(ValueError, match="finite"):
        user_command(0, "velocity", (math.nan, 0.0))


class FrontEnd:
    """A simulated myoelectric user behind an EMG front-end on a serial line: at its decoder's
    rate it sees the newest tracked pose and writes its velocity command as a ``$U`` frame to
    the pseudo-terminal's master; :meth:`gate` is the loop clock's gate (:class:`GatedClock`)."""

    def __init__(self, fd: int, user: MyoelectricUser, source: SerialCommands) -> None:
        self.fd, self.user, self.source = fd, user, source
        self.loop: RigLoop | None = None
        self.sent, self.next = 0, 0.0
        self.frames: list[tuple[float, codec.UserCommand]] = []  # (loop time written, frame)

    def seen(self) -> np.ndarray:
        track = self.loop.last_track if self.loop is not None else None
        if track is None:
            return np.zeros(2)
        return track.alpha * np.array([math.cos(track.gamma), math.sin(track.gamma)])

    def gate(self, t: float) -> None:
        while self.next <= t + 1e-9:
            w = self.user.step(self.next, self.seen())
            frame = user_command(self.sent, "velocity", w)
            os.write(self.fd, codec.encode(frame))
            self.frames.append((t, frame))
            self.sent += 1
            self.next += self.user.period
        deadline = time.monotonic() + 20.0
        while self.source.received < self.sent:  # the host's reader has them all
            assert time.monotonic() < deadline, "the serial reader fell silent"
            time.sleep(2e-4)


def test_an_emg_front_end_on_a_serial_line_completes_a_tac_trial(
    tmp_path: Path,
) -> None:
    trial = _trial(25.0, 20.0, timeout=4.0)
    master, slave = os.openpty()
    source = SerialCommands(os.ttyname(slave))
    user = MyoelectricUser(UserSettings(), np.random.default_rng(3))
    user.aim(trial.target)
    front = FrontEnd(master, user, source)
    drive = LiveDrive(LiveCommands(BEND_MAX), [source])

    def before(loop: RigLoop) -> None:
        front.loop = loop

    try:
        outcome, result, _ = live_run(tmp_path, drive, trial.timeout, GatedClock(front.gate),
                                      before=before)  # fmt: skip
    finally:
        os.close(master)
        os.close(slave)
    assert outcome.completed, outcome.reason
    assert source.received == front.sent >= 0.95 * trial.timeout / user.period
    assert source.lost == 0 and source.rejected == 0
    score = score_trial(result, trial)
    assert score.completed and not score.diverged, score
    assert score.time_to_target < trial.timeout - trial.dwell
    # the reference the loop followed: the integral of the frames' rates [urad/s], each from
    # the cycle it was written before (the arrival the gated clock makes exact)
    truth = LiveCommands(BEND_MAX)
    for t, f in front.frames:
        truth.velocity(t, (f.ux * 1e-6, f.uy * 1e-6))
    assert np.allclose(result.u_ref, truth(result.t)[0], rtol=0, atol=1e-12)
    assert np.abs(result.u_ref).max() > 0.3  # it moved to the 25 degree target


def test_a_recorded_command_file_replays_a_tac_trial_through_the_cli(tmp_path: Path) -> None:
    """``softwrist run --virtual --fast --live file:CMD.csv``: a scripted user's target pose
    (after a reaction time) and a correction by velocity; the log follows the file in time."""
    trial = _trial(30.0, -30.0, timeout=3.0)
    commands = [LiveCommand(0.25, "pose", (trial.target[0] * 0.8, trial.target[1] * 0.8)),
                LiveCommand(1.2, "velocity", (trial.target[0] * 0.4, trial.target[1] * 0.4)),
                LiveCommand(1.7, "velocity", (0.0, 0.0))]  # fmt: skip
    cmd = tmp_path / "commands.csv"
    write_command_file(cmd, commands)
    log = tmp_path / "run.csv"
    status = main(["run", "--virtual", "--fast", "--duration", str(trial.timeout), "--live",
                   f"file:{cmd}", "--log", str(log)])  # fmt: skip
    assert status == 0
    truth = shaped_path()  # the path the file makes
    for c in commands:
        truth.push(c)
    result = live_result(read_rig_log(log), truth)
    u, _, _ = truth(result.t)
    assert np.allclose(result.alpha_ref, u[:, 0], atol=1e-9)  # logged in-plane: gamma = 0
    assert np.all(result.alpha_ref[result.t < 0.25] == 0.0)  # nothing before its time
    score = score_trial(result, trial)
    assert score.completed and not score.diverged, score
    assert 0.25 < score.time_to_target < 1.7 + 0.5


def test_two_target_poses_in_a_command_file_are_followed_through_the_shaper(
    tmp_path: Path,
) -> None:
    """``softwrist run --virtual --fast --live file:CMD.csv`` of two target poses, the second
    while the wrist still moves to the first: the reference the loop logged is the plan a
    shaper of its own makes for those targets at those times, its bounds from
    :func:`shaper_limits` for the run's wrist, motors and tendons; its rate stays within them,
    and the wrist gets to the second target."""
    first, second = (0.35, 0.0), (-0.2, 0.0)  # in the loop's plane (gamma = 0): alpha = ux
    cmd = tmp_path / "commands.csv"
    write_command_file(cmd, [LiveCommand(0.2, "pose", first), LiveCommand(0.45, "pose", second)])
    log = tmp_path / "run.csv"
    status = main(["run", "--virtual", "--fast", "--duration", "2.5", "--live", f"file:{cmd}",
                   "--log", str(log)])  # fmt: skip
    assert status == 0
    limits = shaper_limits(load_wrist(), StepperConfig(), TendonSpringConfig(), BEND_MAX)
    truth = TargetShaper(limits)
    truth.command(0.2, first)
    truth.command(0.45, second)
    result = read_rig_log(log)
    u, ud, _ = truth(result.t)
    assert np.allclose(result.alpha_ref, u[:, 0], rtol=0, atol=1e-8)  # the log's 8 decimals
    assert np.allclose(result.alpha_dot_ref, ud[:, 0], rtol=0, atol=1e-8)
    assert np.all(result.alpha_ref[result.t < 0.2] == 0.0)
    moving = (result.t > 0.2) & (result.t < 0.45)
    assert np.all(result.alpha_dot_ref[moving] > 0.0)  # on its way to the first
    # the per-axis rate in the tendons' frame (at 225 degrees: ux' / sqrt 2 on each axis)
    rate = np.abs(result.alpha_dot_ref) * abs(math.cos(limits.frame))
    assert 0.5 * limits.velocity < rate.max() <= limits.velocity + 1e-8
    late = result.t > 2.0
    assert np.allclose(result.alpha_ref[late], second[0], atol=1e-8)
    assert np.all(np.abs(result.ux[late] - second[0]) < math.radians(2.0))


def test_python_api_commands_drive_the_loop(tmp_path: Path) -> None:
    """:meth:`LiveDrive.command` from the loop's clock: a target pose at 0.2 s, held."""
    trial = _trial(20.0, 135.0, timeout=2.5)
    drive = LiveDrive(shaped_path())
    sent: list[float] = []

    def gate(t: float) -> None:
        if t >= 0.2 and not sent:
            drive.command("pose", trial.target)
            sent.append(t)

    outcome, result, _ = live_run(tmp_path, drive, trial.timeout, GatedClock(gate))
    assert outcome.completed and sent == [pytest.approx(0.2)]
    score = score_trial(result, trial)
    assert score.completed and not score.diverged, score


def test_a_file_replay_pushes_each_command_at_its_own_time() -> None:
    path = LiveCommands(1.0)
    replay = FileReplay([LiveCommand(0.1, "velocity", (1.0, 0.0)),
                         LiveCommand(0.35, "pose", (0.0, 0.2))])  # fmt: skip
    replay.start(path, GatedClock(lambda t: None))
    for t in (0.0, 0.1, 0.2, 0.3):  # the loop's cycles every 0.1 s
        replay.poll(t)
    assert path.received == 1
    replay.poll(0.4)  # late by 0.05 s: pushed with its own time
    assert path.received == 2 and path.now[0] == 0.35
    assert np.allclose(path(np.array([0.35]))[0][0], (0.0, 0.2))


def test_a_command_port_that_dies_stops_the_loop_safely(tmp_path: Path) -> None:
    """The front-end's end of the line closes mid-run (a cable pulled): the reader fails, the
    loop's next cycle raises, and the one safe stop follows (motors ramped, disabled)."""
    master, slave = os.openpty()
    source = SerialCommands(os.ttyname(slave))
    drive = LiveDrive(LiveCommands(BEND_MAX), [source])
    closed: list[float] = []

    def gate(t: float) -> None:
        if t >= 0.3 and not closed:
            os.write(master, codec.encode(user_command(0, "velocity", (0.2, 0.0))))
            deadline = time.monotonic() + 20.0
            while source.received < 1:
                assert time.monotonic() < deadline
                time.sleep(1e-3)
            os.close(master)  # the slave's reads now fail (EIO)
            closed.append(t)
            while source.error is None:
                assert time.monotonic() < deadline, "the reader did not notice"
                time.sleep(1e-3)

    try:
        outcome, _, _ = live_run(tmp_path, drive, 2.0, GatedClock(gate))
    finally:
        os.close(slave)
    assert not outcome.completed and outcome.disabled and outcome.ramped
    assert "command port" in outcome.reason and closed == [pytest.approx(0.3)]
    assert outcome.t_stop < 0.3 + 0.05  # the cycle after the failure


def test_a_live_path_off_the_loops_plane_is_held_to_the_bending_limit(tmp_path: Path) -> None:
    """A target at 90 degrees to the loop's plane (its in-plane angle stays near 0) beyond a
    0.3 rad limit: the tracked |u| crossing the limit stops the run safely."""
    from softwrist.hardware.safety import SafetyLimits

    drive = LiveDrive(shaped_path())
    gate_done: list[float] = []

    def gate(t: float) -> None:
        if t >= 0.1 and not gate_done:
            drive.command("pose", (0.0, 0.5))
            gate_done.append(t)

    outcome, result, _ = live_run(tmp_path, drive, 2.0, GatedClock(gate),
                                  limits=SafetyLimits(alpha_max=0.3))  # fmt: skip
    assert not outcome.completed and outcome.disabled
    assert "|u| =" in outcome.reason and "off the loop's plane" in outcome.reason
    assert np.all(np.abs(result.alpha) < 0.1)  # the in-plane angle never saw it
    assert np.hypot(result.ux, result.uy).max() < 0.3 + 0.1  # stopped soon after the limit
