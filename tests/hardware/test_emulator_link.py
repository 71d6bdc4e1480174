"""SerialLink against the DeviceEmulator on a real pseudo-terminal, including injected faults."""

from __future__ import annotations

import select
import threading
import time
from collections.abc import Callable, Iterator

import numpy as np
import pytest
import serial

from softwrist.errors import DeviceError
from softwrist.hardware.codec import Decoder, Hello, HelloReply, Nack, Ping, StatusReply, encode
from softwrist.hardware.emulator import DeviceEmulator, EmulatorConfig, Faults
from softwrist.hardware.serial_link import LinkConfig, SerialLink
from softwrist.model.actuation import StepperConfig

FAST = StepperConfig(max_speed_steps_s=20000.0, max_accel_steps_s2=400000.0)
GENEROUS = LinkConfig(reply_timeout_s=1.0, boot_timeout_s=5.0, retries=1)

MakeEmulator = Callable[..., DeviceEmulator]
MakeLink = Callable[..., SerialLink]


@pytest.fixture
def make_emulator() -> Iterator[MakeEmulator]:
    started: list[DeviceEmulator] = []

    def make(faults: Faults | None = None, seed: int = 0, **settings: object) -> DeviceEmulator:
        options: dict[str, object] = {"stepper": FAST, "boot_delay_s": 0.05, "watchdog_s": 5.0}
        options.update(settings)
        emulator = DeviceEmulator(
            EmulatorConfig(**options),  # type: ignore[arg-type]
            np.random.default_rng(seed),
            faults,
        )
        started.append(emulator.start())
        return emulator

    yield make
    for emulator in started:
        emulator.stop()


@pytest.fixture
def make_link() -> Iterator[MakeLink]:
    links: list[SerialLink] = []

    def make(port: str, config: LinkConfig = GENEROUS) -> SerialLink:
        link = SerialLink(port, config)
        links.append(link)
        link.open()
        return link

    yield make
    for link in links:
        link.close()


def wait_until_at_rest(link: SerialLink, timeout_s: float = 5.0) -> tuple[int, ...]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        status = link.ping()
        if not status.moving:
            return status.positions
        time.sleep(0.005)
    raise AssertionError("motors did not come to rest")


def test_handshake_reports_version_and_firmware(
    make_emulator: MakeEmulator, make_link: MakeLink
) -> None:
    emulator = make_emulator()
    link = make_link(emulator.port)
    assert link.hello is not None
    assert (link.hello.version, link.hello.firmware_id) == (2, "softwrist-emu-0.2.0")
    assert emulator.boots == 1
    status = link.ping()
    assert not status.enabled and status.positions == (0, 0, 0, 0)


def test_targets_are_reached(make_emulator: MakeEmulator, make_link: MakeLink) -> None:
    emulator = make_emulator()
    link = make_link(emulator.port)
    assert link.enable().enabled
    first = link.send_targets([1200, -800, 0, 4000])
    assert first.moving and first.enabled
    assert wait_until_at_rest(link) == (1200, -800, 0, 4000)
    assert emulator.status().positions == (1200, -800, 0, 4000)
    assert link.counters.retries == 0


def test_disabled_device_ignores_targets(make_emulator: MakeEmulator, make_link: MakeLink) -> None:
    link = make_link(make_emulator().port)
    link.enable()
    link.send_targets([100, 100, 100, 100])
    wait_until_at_rest(link)
    assert not link.disable().enabled
    link.send_targets([-500, 0, 0, 0])
    time.sleep(0.05)
    assert link.ping().positions == (100, 100, 100, 100)


def test_estop_latches_until_enable(make_emulator: MakeEmulator, make_link: MakeLink) -> None:
    emulator = make_emulator(stepper=StepperConfig(max_speed_steps_s=2000.0))
    link = make_link(emulator.port)
    link.enable()
    link.send_targets([6000, 0, 0, 0])
    time.sleep(0.05)
    stopped = link.estop()
    assert stopped.estopped and not stopped.enabled
    assert 0 < stopped.positions[0] < 6000
    link.send_targets([0, 0, 0, 0])
    time.sleep(0.05)
    assert link.ping().positions == stopped.positions
    resumed = link.enable()
    assert resumed.enabled and not resumed.estopped


def test_out_of_range_target_is_refused(make_emulator: MakeEmulator, make_link: MakeLink) -> None:
    link = make_link(make_emulator().port)
    link.enable()
    with pytest.raises(DeviceError, match="OUT_OF_RANGE"):
        link.send_targets([0, 0, 0, 10**6])
    assert link.is_open and link.ping().enabled


def test_watchdog_disables_motors_when_commands_stop(
    make_emulator: MakeEmulator, make_link: MakeLink
) -> None:
    link = make_link(make_emulator(watchdog_s=0.4).port)
    link.enable()
    for _ in range(15):  # keep-alive every 10-20 ms for longer than watchdog_s
        assert link.ping().enabled
        time.sleep(0.01)
    time.sleep(0.9)
    status = link.ping()
    assert status.watchdog_tripped and not status.enabled
    assert link.enable().enabled and not link.ping().watchdog_tripped


def test_frames_that_arrived_while_the_device_was_busy_feed_the_watchdog(
    make_emulator: MakeEmulator, make_link: MakeLink
) -> None:
    """As the firmware's loop: drain the receive buffer first, then check the watchdog."""
    emulator = make_emulator(watchdog_s=0.3)
    link = make_link(emulator.port)
    assert link.enable().enabled
    replies: list[bool] = []
    with emulator._lock:  # the device thread is held (descheduled) for 0.6 s > watchdog_s
        pinger = threading.Thread(target=lambda: replies.append(link.ping().watchdog_tripped))
        time.sleep(0.1)
        pinger.start()  # the PING is in the device's buffer 0.5 s before the device wakes
        time.sleep(0.5)
    pinger.join(timeout=5.0)
    assert replies == [False]
    assert link.ping().enabled


def test_reopening_resets_the_board(make_emulator: MakeEmulator, make_link: MakeLink) -> None:
    emulator = make_emulator()
    link = make_link(emulator.port)
    link.enable()
    link.send_targets([300, 0, 0, 0])
    wait_until_at_rest(link)
    link.close()
    again = make_link(emulator.port)
    status = again.ping()
    assert emulator.boots == 2
    assert status.positions == (0, 0, 0, 0) and not status.enabled


def test_bytes_sent_while_booting_are_lost(make_emulator: MakeEmulator) -> None:
    emulator = make_emulator(boot_delay_s=0.3)
    with serial.Serial(emulator.port, timeout=2.0) as port:
        port.write(encode(Hello(1)))  # during boot: discarded, never answered
        banner = port.readline()
    assert banner.startswith(b"$B,2,") and banner.endswith(b"\n")
    assert emulator.boot_discarded_bytes > 0


def test_dropped_and_garbage_bytes_are_rejected_and_counted(
    make_emulator: MakeEmulator, make_link: MakeLink
) -> None:
    faults = Faults(drop_probability=0.003, garbage_probability=0.003)
    emulator = make_emulator(faults=faults, seed=7)
    link = make_link(emulator.port, LinkConfig(reply_timeout_s=0.05, retries=12))
    link.enable()
    rng = np.random.default_rng(3)
    for _ in range(25):
        target = rng.integers(-3000, 3000, size=4)
        link.send_targets(target)
    emulator.inject_garbage(64)
    time.sleep(0.02)
    faults.drop_probability = faults.garbage_probability = 0.0
    final = link.send_targets(target)
    assert wait_until_at_rest(link) == tuple(int(x) for x in target)
    counters = link.counters
    assert counters.garbage_bytes + counters.rejected_frames > 0
    assert counters.retries > 0
    assert final.rx_errors > 0 and emulator.status().rx_errors == final.rx_errors
    retries = counters.retries
    for _ in range(10):  # communication goes on, clean again
        link.ping()
    assert link.counters.retries == retries


def test_late_replies_time_out_then_are_discarded(
    make_emulator: MakeEmulator, make_link: MakeLink
) -> None:
    faults = Faults()
    link = make_link(make_emulator(faults=faults).port, LinkConfig(reply_timeout_s=0.15, retries=0))
    faults.reply_delay_s = 0.02
    link.ping()
    assert link.last_rtt_s >= 0.02
    faults.reply_delay_s = 0.5
    with pytest.raises(DeviceError, match="no reply"):
        link.ping()
    faults.reply_delay_s = 0.0
    time.sleep(0.6)
    assert link.ping().seq == link.counters.requests  # the fresh reply, not the late one
    assert link.counters.stale_replies == 1


def test_unplug_mid_run_is_detected_by_the_io_error_not_a_timeout(
    make_emulator: MakeEmulator, make_link: MakeLink
) -> None:
    emulator = make_emulator()
    link = make_link(emulator.port)
    link.enable()
    timer = threading.Timer(0.1, emulator.unplug)
    timer.start()
    try:
        with pytest.raises(DeviceError) as info:
            for k in range(1_000_000):
                link.send_targets([k % 500, 0, 0, 0])
        detected = time.monotonic()
    finally:
        timer.join()
    assert emulator.unplugged_at is not None
    # the port's I/O error (under 1 ms when idle), not the 2 x 1 s of reply timeouts it would
    # take to notice a silent device; a loaded machine may run this thread late, not that late
    assert "no reply" not in str(info.value) and "failed" in str(info.value), info.value
    assert detected - emulator.unplugged_at < GENEROUS.reply_timeout_s / 2
    assert "\n" not in str(info.value) and not link.is_open
    with pytest.raises(DeviceError, match="cannot open"):
        SerialLink(emulator.port, GENEROUS).open()


def test_stalled_device_gives_write_timeout(
    make_emulator: MakeEmulator, make_link: MakeLink
) -> None:
    faults = Faults()
    config = LinkConfig(reply_timeout_s=0.1, write_timeout_s=0.2, retries=0)
    link = make_link(make_emulator(faults=faults).port, config)
    faults.stalled = True
    with pytest.raises(DeviceError, match="no reply"):
        link.ping()
    with pytest.raises(DeviceError, match="timed out after 0.2 s") as info:
        for _ in range(100_000):  # a pty buffers about 20 kB before writes block
            link.stream_targets([1, 2, 3, 4])
    assert "\n" not in str(info.value) and not link.is_open


def test_a_write_that_went_through_is_no_stall_however_late_the_thread_runs(
    make_emulator: MakeEmulator, make_link: MakeLink, monkeypatch: pytest.MonkeyPatch
) -> None:
    # A loaded machine, as pyserial's own timer sees it: a second passes between any two of
    # its reads of the clock (pyserial 3.5's write then raises though every byte went out).
    fake = iter(range(0, 10**9))
    monkeypatch.setattr(serial.serialutil.Timeout, "TIME", staticmethod(lambda: float(next(fake))))
    with pytest.raises(serial.SerialTimeoutException):  # the premise: pyserial's write raises
        probe = serial.Serial(make_emulator().port, timeout=0.1, write_timeout=0.2)
        try:
            probe.write(encode(Ping(1)))
        finally:
            probe.close()
    config = LinkConfig(reply_timeout_s=1.0, write_timeout_s=0.2, retries=0, boot_timeout_s=5.0)
    link = make_link(make_emulator().port, config)
    for k in range(20):
        assert link.send_targets([k, 0, 0, 0]).seq >= 0  # written, answered, never a stall
    assert link.is_open


def test_streaming_replies_are_matched(make_emulator: MakeEmulator, make_link: MakeLink) -> None:
    link = make_link(make_emulator().port)
    seqs = [link.stream_targets([k, 0, 0, 0]) for k in range(20)]
    replies: list[int] = []
    deadline = time.monotonic() + 5.0
    while len(replies) < 20 and time.monotonic() < deadline:
        replies += [r.seq for r in link.poll_replies()]
        time.sleep(0.002)
    assert replies == seqs


def test_unknown_port_gives_one_line_device_error() -> None:
    with pytest.raises(DeviceError, match="cannot open serial port /dev/softwrist-nope") as info:
        SerialLink("/dev/softwrist-nope").open()
    assert "\n" not in str(info.value)


def test_port_is_exclusive(make_emulator: MakeEmulator, make_link: MakeLink) -> None:
    emulator = make_emulator()
    make_link(emulator.port)
    with pytest.raises(DeviceError, match="cannot open"):
        SerialLink(emulator.port, GENEROUS).open()


def test_version_mismatch_is_refused(make_emulator: MakeEmulator) -> None:
    emulator = make_emulator(protocol_version=1)
    link = SerialLink(emulator.port, GENEROUS)
    with pytest.raises(DeviceError, match="protocol version 1, expected 2"):
        link.open()
    assert not link.is_open


def test_missing_banner_times_out(make_emulator: MakeEmulator) -> None:
    emulator = make_emulator(boot_delay_s=10.0)
    config = LinkConfig(boot_timeout_s=0.2)
    with pytest.raises(DeviceError, match="no boot banner"):
        SerialLink(emulator.port, config).open()


def test_frames_of_device_types_are_dropped_and_counted(make_emulator: MakeEmulator) -> None:
    """An echo of the device's own replies gets no answer (no NACK storm), only a count."""
    emulator = make_emulator()
    echoes = [StatusReply(3, (1, 2, 3, 4), 1, 0), HelloReply(1), Nack(3, 1)]
    with serial.Serial(emulator.port, timeout=2.0) as port:
        assert port.readline().startswith(b"$B,")
        port.write(b"".join(encode(m) for m in echoes) + encode(Ping(9)))
        replies = Decoder().feed(port.readline())
    assert len(replies) == 1 and isinstance(replies[0], StatusReply)
    assert replies[0].seq == 9 and replies[0].rx_errors == len(echoes)


def test_one_percent_lost_bytes_cost_retries_never_a_request(
    make_emulator: MakeEmulator, make_link: MakeLink
) -> None:
    """1 % of the bytes dropped and 1 % garbage each way: about half the exchanges lose a byte;
    every request still gets its reply within the retry budget, and the retries are counted."""
    faults = Faults()
    emulator = make_emulator(faults=faults, seed=11)
    # a generous time budget: a shared machine may hold this thread for longer than a rig
    # would wait; what is tested is that the lost replies are retried and counted
    link = make_link(emulator.port, LinkConfig(reply_timeout_s=0.005, retries=50,
                                               retry_budget_s=2.0))  # fmt: skip
    link.enable()
    faults.drop_probability = faults.garbage_probability = 0.01
    for k in range(200):
        assert link.send_targets([k, -k, 2 * k, 0]).seq == link.counters.requests
    c = link.counters
    assert c.failed_requests == 0 and c.replies >= 201
    assert c.retries >= 60 and c.retries == c.timeouts  # every lost reply retried
    assert c.rejected_frames > 0


def test_retry_budget_bounds_a_request_below_the_watchdog(
    make_emulator: MakeEmulator, make_link: MakeLink
) -> None:
    faults = Faults()
    link = make_link(make_emulator(faults=faults).port,
                     LinkConfig(reply_timeout_s=0.01, retries=1000, retry_budget_s=0.1))  # fmt: skip
    faults.stalled = True  # nothing comes back: every attempt waits its full 10 ms
    with pytest.raises(DeviceError, match="no reply .* within 0.1 s"):
        link.ping()
    c = link.counters
    assert 2 <= c.retries + 1 <= 11  # the time budget, not the count, ended the request
    assert c.failed_requests == 1 and c.timeouts == c.retries + 1
    with pytest.raises(Exception, match="retry_budget_s"):
        LinkConfig(retry_budget_s=0.0)


class _Host:
    """The host's side of the pty for the device thread's bookkeeping: its opens and closes as
    the open watch logs them, and the hang-up state the thread samples. A late act happens
    right after the thread's first look of a round (the log or the hang-up state), before its
    second."""

    fd = 0

    def __init__(self) -> None:
        self.open, self.opens, self.log, self.late = False, 0, list[int](), False

    def act(self) -> None:
        self.open = not self.open
        self.opens += self.open
        self.log.append(0x20 if self.open else 0x08)  # IN_OPEN, IN_CLOSE_NOWRITE

    def events(self) -> list[int]:
        out, self.log = self.log, []
        self.act_if_late()
        return out

    def poll(self, timeout: int) -> list[tuple[int, int]]:
        state = [] if self.open else [(0, select.POLLHUP)]
        self.act_if_late()
        return state

    def act_if_late(self) -> None:
        if self.late:
            self.late = False
            self.act()


@pytest.mark.parametrize("seed", range(20))
def test_one_boot_per_open_whatever_the_thread_sees(seed: int) -> None:
    """The board resets once each time the host opens the closed port, however the device
    thread's rounds fall between the host's opens and closes (under load the thread is
    descheduled anywhere: it once booted twice for one reopen), and it talks only to an open
    port. Truth: the host's own sequence of opens and closes."""
    rng = np.random.default_rng(seed)
    emulator = DeviceEmulator(EmulatorConfig(stepper=FAST), np.random.default_rng(0))
    host = _Host()
    emulator._watch = host  # type: ignore[assignment]
    for k in range(300):
        for _ in range(int(rng.integers(0, 4))):
            host.act()
        host.late = bool(rng.random() < 0.3)
        connected = emulator._track_host(k * 1e-3, host)  # type: ignore[arg-type]
        assert not connected or host.open
    emulator._track_host(1.0, host)  # type: ignore[arg-type]
    assert emulator.boots == host.opens
