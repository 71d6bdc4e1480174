"""SerialLink against the real sketch under simavr (Uno and Mega), the steps counted on its pins."""

from __future__ import annotations

import itertools
import time
from collections.abc import Iterator

import numpy as np
import pytest
import serial
from conftest import CPU_HZ, MakeBoard, SimBoard

from softwrist.errors import DeviceError
from softwrist.hardware.codec import (
    PROTOCOL_VERSION,
    Banner,
    Decoder,
    HelloReply,
    Nack,
    Ping,
    StatusReply,
    encode,
)
from softwrist.hardware.serial_link import LinkConfig, SerialLink

# The simulation runs at 0.3-1x real time on a loaded machine: generous wall-clock timeouts.
SLOW = LinkConfig(reply_timeout_s=1.0, boot_timeout_s=10.0, retries=1)


@pytest.fixture
def board(make_board: MakeBoard, board_name: str) -> SimBoard:
    return make_board(board_name)


@pytest.fixture
def link(board: SimBoard) -> Iterator[SerialLink]:
    with SerialLink(board.port, SLOW) as opened:
        yield opened


def wait_at_rest(link: SerialLink, timeout_s: float = 30.0) -> StatusReply:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        status = link.ping()
        if not status.moving:
            return status
        time.sleep(0.02)
    raise AssertionError("motors did not come to rest")


def reversals(board: SimBoard, motor: int) -> int:
    steps = [p.step for p in board.pulses() if p.motor == motor]
    return sum(1 for a, b in itertools.pairwise(steps) if a != b)


def test_handshake_and_reset_on_open(board: SimBoard, link: SerialLink) -> None:
    assert link.hello is not None
    assert (link.hello.version, link.hello.firmware_id) == (PROTOCOL_VERSION, "softwrist-fw-0.2.0")
    status = link.ping()
    assert not status.enabled and status.positions == (0, 0, 0, 0) and status.rx_errors == 0
    link.enable()
    link.send_targets([40, 0, 0, 0])
    assert wait_at_rest(link).positions == (40, 0, 0, 0)
    link.close()
    with SerialLink(board.port, SLOW) as again:  # opening the port resets the board
        assert again.ping().positions == (0, 0, 0, 0)
    assert board.resets == 2


def test_moves_end_on_target_without_overshoot(board: SimBoard, link: SerialLink) -> None:
    """Every pulse on the STEP pins is counted: a move takes exactly |target - start| steps."""
    link.enable()
    link.send_targets([100, -200, 300, 0])
    assert wait_at_rest(link).positions == (100, -200, 300, 0) == board.steps_taken()
    assert [pulse_count(board, m) for m in range(4)] == [100, 200, 300, 0]
    assert [reversals(board, m) for m in range(4)] == [0, 0, 0, 0]
    link.send_targets([-150, 100, 300, 1000])
    assert wait_at_rest(link).positions == (-150, 100, 300, 1000) == board.steps_taken()
    assert [pulse_count(board, m) for m in range(4)] == [350, 500, 300, 1000]
    assert [reversals(board, m) for m in range(4)] == [1, 1, 0, 0]  # the commanded ones only
    for motor in range(4):
        cycles = np.array([p.cycle for p in board.pulses() if p.motor == motor]) / CPU_HZ
        assert np.diff(cycles)[-1] > 2e-3  # arrives below 500 steps/s: braked, not cut off
        window = cycles[20:] - cycles[:-20]  # 20 steps at most at MAX_SPEED = 4000 steps/s
        assert window.size == 0 or window.min() > 0.95 * 20 / 4000


def pulse_count(board: SimBoard, motor: int) -> int:
    return sum(1 for p in board.pulses() if p.motor == motor)


def test_no_step_pulse_reaches_a_disabled_driver(board: SimBoard, link: SerialLink) -> None:
    link.enable()
    for k, stop in enumerate([link.disable, link.estop, link.disable, link.estop, link.disable]):
        sign = 1 if k % 2 == 0 else -1
        link.send_targets([sign * 3000, -sign * 3000, sign * 3000, -sign * 3000])
        while abs(link.ping().positions[0]) < 400:  # stop in the middle of the move, at speed
            pass
        stopped = stop()
        assert not stopped.enabled and stopped.estopped == (stop == link.estop)
        time.sleep(0.05)
        assert link.ping().positions == stopped.positions  # nothing moves while disabled
        assert board.steps_taken() == stopped.positions  # and every step counted was taken
        link.enable()
    assert all(p.enabled for p in board.pulses())
    assert len(board.enable_levels()) == 2 * 5 + 1


def test_estop_latches_and_disabled_targets_are_ignored(board: SimBoard, link: SerialLink) -> None:
    link.enable()
    stopped = link.estop()
    assert stopped.estopped and not stopped.enabled
    assert not link.send_targets([500, 0, 0, 0]).enabled
    board.wait_sim(0.1)
    assert link.ping().positions == (0, 0, 0, 0) and link.ping().estopped
    resumed = link.enable()
    assert resumed.enabled and not resumed.estopped
    board.wait_sim(0.1)
    assert link.ping().positions == (0, 0, 0, 0)  # no jump to the target sent while disabled


def test_out_of_range_target_is_refused(board: SimBoard, link: SerialLink) -> None:
    link.enable()
    with pytest.raises(DeviceError, match="OUT_OF_RANGE"):
        link.send_targets([0, 0, 6401, 0])
    with pytest.raises(DeviceError, match="OUT_OF_RANGE"):
        link.send_targets([-6401, 0, 0, 0])
    assert link.is_open and link.ping().enabled
    assert link.send_targets([-6400, 0, 0, 6400]).moving  # the limits themselves are in range


def test_watchdog_disables_the_motors_when_commands_stop(board: SimBoard, link: SerialLink) -> None:
    link.enable()
    started = board.sim_seconds()
    while board.sim_seconds() < started + 0.8:  # keep-alive: frames more often than 500 ms
        assert link.ping().enabled
        time.sleep(0.02)
    board.wait_sim(0.6)  # silence for longer than the firmware's WATCHDOG_MS
    status = link.ping()
    assert status.watchdog_tripped and not status.enabled
    assert board.enable_levels()[-1][1] == 1  # the ENABLE pin really went high
    assert link.enable().enabled and not link.ping().watchdog_tripped


def raw_reply(port: serial.Serial, decoder: Decoder) -> list[object]:
    return list(decoder.feed(port.readline()))


def test_framing_crc_and_device_tags_on_the_wire(board: SimBoard) -> None:
    """Bad frames get no reply and are counted; frames of device types are dropped, not NACKed."""
    decoder = Decoder()
    with serial.Serial(board.port, timeout=5.0) as port:
        assert raw_reply(port, decoder) == [Banner(PROTOCOL_VERSION, "softwrist-fw-0.2.0")]
        rejected = [
            b"$P,1*B72E\n",  # wrong CRC
            b"$H,1*12\n",  # version 1's CRC-8
            b"$p,1*" + encode(Ping(1))[5:],  # CRC of another payload
            encode(StatusReply(3, (1, 2, 3, 4), 1, 0)),  # device types: dropped and counted
            encode(HelloReply(1, 2, "x")),
            encode(Nack(3, 1)),
            b"$P,70000*" + f"{0:04X}".encode() + b"\n",
        ]
        port.write(b"".join(rejected) + b"xyz")  # and three stray bytes
        port.write(encode(Ping(65535))[:4])  # a frame split across writes
        time.sleep(0.05)
        port.write(encode(Ping(65535))[4:-1] + b"\r\n")  # with CRLF
        replies = raw_reply(port, decoder)
    assert len(replies) == 1 and isinstance(replies[0], StatusReply)
    assert replies[0].seq == 65535 and replies[0].rx_errors == len(rejected) + 3


def test_streamed_targets_are_answered_in_order(board: SimBoard, link: SerialLink) -> None:
    link.enable()
    seqs = [link.stream_targets([k, -k, 0, 0]) for k in range(20)]
    got: list[int] = []
    deadline = time.monotonic() + 30.0
    while len(got) < len(seqs) and time.monotonic() < deadline:
        got += [r.seq for r in link.poll_replies()]
        time.sleep(0.01)
    assert got == seqs
    assert wait_at_rest(link).positions == (19, -19, 0, 0) == board.steps_taken()
