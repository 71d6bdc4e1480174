"""On-board control in the emulator: negotiation, modes, and the board's side against the Python
paper design.

Independent truth for the board's side (:class:`OnboardState`: the exported library in single
precision through ctypes, the message times and units, the reference segment, the travel at the
reference pose): the Python controller the simulator runs (``PlanarAdapter`` around ``IDMPC``,
pose policy ``reference``) fed the same frames on the same times.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator

import numpy as np
import pytest

from softwrist.control.command import Frame
from softwrist.control.paths import LinePath
from softwrist.control.reference import Reference
from softwrist.errors import DeviceError
from softwrist.hardware import codec
from softwrist.hardware.emulated_controller import (
    BoardController,
    OnboardState,
    SegmentPath,
    board_controller,
    unwrap_us,
)
from softwrist.hardware.emulator import DeviceEmulator, EmulatorConfig
from softwrist.hardware.onboard import OnboardLink, microradians, microseconds
from softwrist.hardware.serial_link import LinkConfig, SerialLink
from softwrist.model.actuation import StepperConfig
from softwrist.model.params import WristParams
from softwrist.simulation.controllers import make_controller

MODEL = WristParams()
GAMMA = 0.4
FAST = LinkConfig(reply_timeout_s=0.1, retries=2)


@pytest.fixture(scope="module")
def board() -> BoardController:
    return board_controller(MODEL, GAMMA)


@pytest.fixture
def emulator(board: BoardController) -> Iterator[DeviceEmulator]:
    config = EmulatorConfig(boot_delay_s=0.02, watchdog_s=2.0)
    with DeviceEmulator(config, np.random.default_rng(1), controller=board) as em:
        yield em


def test_unwrap_takes_the_stamp_nearest_the_clock() -> None:
    assert unwrap_us(microseconds(12.345678), 12.3) == pytest.approx(12.345678, abs=1e-9)
    wrap = 2**32 * 1e-6  # 4294.967296 s
    assert unwrap_us(5, wrap - 0.001) == pytest.approx(wrap + 5e-6, abs=1e-9)
    assert unwrap_us(2**32 - 5, wrap + 0.001) == pytest.approx(wrap - 5e-6, abs=1e-9)


def test_a_segment_is_the_hosts_quintic_in_the_plane() -> None:
    ref = Reference(start=0.1, target=0.6, t0=0.5, duration=1.3)
    e = np.array([math.cos(GAMMA), math.sin(GAMMA)])
    seg = SegmentPath(0.5, 1.3, (0.1 * e[0], 0.1 * e[1]), (0.6 * e[0], 0.6 * e[1]))
    t = np.linspace(0.0, 2.5, 101)
    for ours, truth in zip(seg(t), LinePath(ref, GAMMA)(t), strict=True):
        np.testing.assert_allclose(ours, truth, atol=1e-12)
    np.testing.assert_allclose([seg.pose(float(x)) for x in t], LinePath(ref, GAMMA)(t)[0])
    step = SegmentPath(1.0, 0.0, (0.0, 0.0), (0.0, 0.3))(np.array([0.999, 1.0]))[0]
    np.testing.assert_allclose(step, [[0.0, 0.0], [0.0, 0.3]], atol=1e-15)


def test_the_board_commands_what_the_python_design_commands(board: BoardController) -> None:
    """2.5 s of the move with a noisy 30 Hz camera on the quintic: the motor targets of the
    board's side and of the Python design at the reference pose agree to one microstep."""
    stepper = StepperConfig()
    ref = Reference(start=0.0, target=0.55, t0=0.3, duration=1.2)
    line = LinePath(ref, GAMMA)
    python = make_controller("paper", MODEL, GAMMA, rate_hz=1000.0, pose="reference")
    python.reset(LinePath(Reference(kind="step", start=0.0, target=0.0, t0=0.0), GAMMA))
    python.follow(line)
    t0_us = 2**32 - 700_000  # the controller clock wraps 0.7 s into the run
    state = OnboardState(board, t0_us, now=0.0, stepper=stepper)
    t0 = t0_us * 1e-6
    state.receive(codec.PathSegment(1, microseconds(t0 + ref.t0), round(ref.duration * 1e6),
                                    (0, 0), microradians(0.55 * np.array([math.cos(GAMMA),
                                                                          math.sin(GAMMA)]))))  # fmt: skip
    rng = np.random.default_rng(7)
    worst, moved = 0.0, 0.0
    for k in range(2500):
        frame = None
        if k % 33 == 5:  # exposed 5 ms ago, as the loop stamps it
            t_exp = (k - 5) * 1e-3
            u = line(np.array([t_exp]))[0][0] * 0.9 + rng.normal(0.0, 1e-3, 2)
            u_sent = np.array(microradians(u)) * 1e-6
            state.receive(codec.CameraFrame(k, microseconds(t0 + t_exp), microradians(u)))
            frame = Frame(t_exp, u_sent)
        (board_targets,) = list(state.run_until((k + 0.5) * 1e-3, lambda t: None))
        cmd = python.update(k * 1e-3, frame)
        truth = np.rint(np.asarray(cmd.travel) * stepper.steps_per_metre)
        worst = max(worst, float(np.max(np.abs(board_targets - truth))))
        moved = max(moved, float(np.max(np.abs(truth))))
    assert moved > 300  # the move is real: hundreds of microsteps
    print(f"worst target difference {worst:g} microsteps of {moved:g}")
    assert worst <= 1.0  # measured: 1 (single vs double precision, rounding to a microstep)


def test_a_version2_host_gets_version2(emulator: DeviceEmulator) -> None:
    with SerialLink(emulator.port, FAST) as link:
        assert link.hello is not None and link.hello.version == 2
        before = link.ping().rx_errors
        link._write(codec.encode(codec.SetMode(999, 1, 0)))  # a version 3 frame: dropped
        status = link.ping()
        assert status.rx_errors == before + 1 and not status.flags & codec.StatusFlag.ONBOARD


def test_a_version2_board_is_refused_by_the_onboard_link(board: BoardController) -> None:
    config = EmulatorConfig(boot_delay_s=0.02, protocol_version=2)
    with DeviceEmulator(config, np.random.default_rng(2), controller=board) as em:
        link = OnboardLink(em.port, FAST)
        with pytest.raises(DeviceError, match="protocol version 2, expected 3 for on-board"):
            link.open()
        assert not link.is_open


def test_modes_refuse_what_belongs_to_the_other(emulator: DeviceEmulator) -> None:
    with OnboardLink(emulator.port, FAST) as link:
        assert link.hello is not None and link.hello.version == 3
        link.enable()
        with pytest.raises(DeviceError, match="refused FRAME: WRONG_MODE"):
            link.send_frame(0.0, np.zeros(2))
        status = link.set_mode(codec.Mode.ONBOARD, 10.0)
        assert status.flags & codec.StatusFlag.ONBOARD
        assert abs(status.t_us - 10_000_000) < 50_000
        with pytest.raises(DeviceError, match="refused TARGET: WRONG_MODE"):
            link.send_targets(np.zeros(4))
        link.send_segment(Reference(start=0.0, target=0.5, t0=10.1, duration=0.5), GAMMA)
        time.sleep(0.8)
        moved = link.get_status()
        assert max(abs(p) for p in moved.targets) > 200  # the board's controller moves
        assert moved.control & 1  # the outer MPC ran since the last status
        held = link.set_mode(codec.Mode.HOST_TARGETS, 0.0)
        assert not held.flags & codec.StatusFlag.ONBOARD
        time.sleep(0.1)
        assert link.get_status().targets == held.targets  # the last target is kept
        assert link.send_targets(np.zeros(4)).enabled  # host targets again
        link.set_mode(codec.Mode.ONBOARD, 0.0)
        assert not link.disable().enabled
        assert not link.get_status().flags & codec.StatusFlag.ONBOARD  # DISABLE ends it


def test_a_board_without_a_controller_refuses_onboard_mode() -> None:
    with DeviceEmulator(EmulatorConfig(boot_delay_s=0.02), np.random.default_rng(3)) as em:
        with OnboardLink(em.port, FAST) as link:
            with pytest.raises(DeviceError, match="NO_CONTROLLER"):
                link.set_mode(codec.Mode.ONBOARD, 0.0)
