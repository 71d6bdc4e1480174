"""Fault injection through the Python API: every fault ends in the safe stop, motors disabled.

"Disabled" is read from the device's side: the emulator's own flags (or its watchdog having
tripped), never what the host believes. Each test also reads the stop row and its cause back
from the log.
"""

from __future__ import annotations

import errno
import math
import os
import signal
import time
import tracemalloc
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_virtual_rig import run_virtual

from softwrist.hardware.codec import StatusFlag
from softwrist.hardware.emulator import EmulatorConfig, Faults
from softwrist.hardware.loop import RealTimeClock, RigLoop, RunOutcome
from softwrist.hardware.safety import SafetyLimits, stop_signals
from softwrist.hardware.serial_link import LinkConfig
from softwrist.hardware.virtual import VirtualRig
from softwrist.io import rig_log
from softwrist.io.logs import read_columns
from softwrist.io.rig_log import RigLogWriter, log_columns, read_rig_log, read_rig_log_events
from softwrist.io.run_stats import RunMetrics, TimingStats
from softwrist.model.actuation import StepperConfig
from softwrist.simulation.metrics import compute_metrics

#: Retries as ``softwrist run`` sets them in real time (5 ms attempts within 0.25 s).
LINK_RT = LinkConfig(reply_timeout_s=0.005, retries=50, retry_budget_s=0.25)
#: ... and with ``--fast`` (simulated time, whatever the load of the machine).
LINK_FAST = LinkConfig(reply_timeout_s=0.05, retries=50, retry_budget_s=2.5)
COUNTS: dict[str, int] = {}  # faults injected per class (printed with -s)


@pytest.fixture
def rigs() -> Iterator[list[VirtualRig]]:
    made: list[VirtualRig] = []
    yield made
    for rig in made:
        rig.close()


def device_enabled(rig: VirtualRig) -> bool:
    return bool(rig.emulator.status().flags & StatusFlag.ENABLED)


def stop_rows(path: Path) -> list[tuple[float, int, str]]:
    return [e for e in read_rig_log_events(path) if e[1] & rig_log.FLAG_STOPPING]


def assert_safe_stop(
    outcome: RunOutcome, rig: VirtualRig, path: Path, cause: str, fault: str
) -> None:
    """Ramp and disable confirmed; the device disabled; the stop row names the cause."""
    COUNTS[fault] = COUNTS.get(fault, 0) + 1
    assert cause in outcome.reason, outcome.reason
    assert outcome.disabled and outcome.ramped, outcome.stop_problem
    assert not device_enabled(rig)  # the emulator's own state
    events = stop_rows(path)
    assert events[0][2].startswith(f"safe stop: {outcome.reason}")
    assert events[-1][2] == "motors disabled: confirmed by the device"
    ramp = read_rig_log(path, include_stop=True)
    assert ramp.t.size > read_rig_log(path).t.size  # the ramp rows are there, parseable


def raise_at(t_fault: float, real: Any, exc: BaseException, clock: Any) -> Any:
    def wrapped(*args: Any, **kwargs: Any) -> Any:
        if clock.now() >= t_fault:
            raise exc
        return real(*args, **kwargs)

    return wrapped


@pytest.mark.parametrize(
    ("component", "controller"),
    [
        ("tracker", "robust"),
        ("estimator", "robust"),
        ("controller", "robust"),
        ("controller step", "paper"),
        ("controller tensions", "paper"),
        ("on_cycle hook", "paper"),
        ("rig", "robust"),
    ],
)
def test_an_exception_in_each_component_ends_in_the_safe_stop(
    tmp_path: Path, rigs: list[VirtualRig], component: str, controller: str
) -> None:
    boom = RuntimeError(f"injected into the {component}, with a comma")

    def setup(loop: RigLoop, rig: VirtualRig) -> None:
        c = loop.clock
        if component == "tracker":
            loop.tracker.update = raise_at(0.8, loop.tracker.update, boom, c)  # type: ignore[method-assign]
        elif component == "estimator":  # also breaks the safe stop's own pose estimate
            loop.estimator.predict = raise_at(0.8, loop.estimator.predict, boom, c)  # type: ignore[method-assign]
        elif component == "controller":
            loop.commander.ctrl.update = raise_at(0.8, loop.commander.ctrl.update, boom, c)  # type: ignore[method-assign]
        elif component == "controller step":
            loop.commander.ctrl.ctrl.step = raise_at(0.8, loop.commander.ctrl.ctrl.step, boom, c)  # type: ignore[method-assign]
        elif component == "controller tensions":
            loop.commander.ctrl.ctrl.tensions = raise_at(
                0.8, loop.commander.ctrl.ctrl.tensions, boom, c
            )  # type: ignore[method-assign]
        elif component == "on_cycle hook":  # where the ROS bridge drives the loop
            loop.on_cycle = raise_at(0.8, lambda lp, t: None, boom, c)
        else:
            rig.advance = raise_at(0.8, rig.advance, boom, c)  # type: ignore[method-assign]

    outcome, rig, path = run_virtual(tmp_path, rigs, duration=1.5, setup=setup,
                                     controller=controller)  # fmt: skip
    stage = component.split()[0] if component.startswith("controller") else component
    assert outcome.reason == f"{stage} failed: RuntimeError: {boom}"
    assert abs(outcome.t_stop - 0.8) < 0.011
    assert_safe_stop(outcome, rig, path, "with a comma", f"exception: {component}")


def test_nan_estimate_stops_and_ramps_at_the_last_finite_pose(
    tmp_path: Path, rigs: list[VirtualRig]
) -> None:
    def setup(loop: RigLoop, rig: VirtualRig) -> None:
        real = loop.estimator.predict

        def bad(t: float):  # type: ignore[no-untyped-def]
            est = real(t)
            return est if t < 1.0 else type(est)(t, math.nan, math.nan, est.holding, est.age_s)

        loop.estimator.predict = bad  # type: ignore[method-assign]

    outcome, rig, path = run_virtual(tmp_path, rigs, duration=1.5, setup=setup)
    assert_safe_stop(outcome, rig, path, "finite", "NaN estimate")  # the MPC refuses it first
    c = read_columns(path)
    ramp = (c["flags"].astype(int) & rig_log.FLAG_STOPPING != 0) & np.isfinite(c["motor_F1_pos"])
    assert ramp.sum() == 20  # every ramp target went out (none was NaN) and was answered


class FullDiskWriter(RigLogWriter):
    """A real writer whose disk fills after ``room`` bytes (ENOSPC), the reserve excepted."""

    def __init__(self, *args: Any, room: int, reserve_bytes: int, **kwargs: Any) -> None:
        self.room, self.written, self.reserved = room, 0, reserve_bytes
        super().__init__(*args, reserve_bytes=reserve_bytes, **kwargs)

    def _put(self, data: bytes) -> None:
        freed = self.reserved if self.reserved and self._reserve is None else 0
        free = self.room - self.written + freed
        if len(data) > free:
            os.write(self._fd, data[: max(free, 0)])  # what fits, then the disk is full
            self.written += max(free, 0)
            self._partial = True
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        super()._put(data)
        self.written += len(data)


class BrokenDiskWriter(RigLogWriter):
    """A real writer whose device fails every write (EIO) once ``after`` rows are written; it
    counts the writes asked of it (``puts``)."""

    def __init__(self, *args: Any, after: int, **kwargs: Any) -> None:
        self.after, self.puts = after, 0
        super().__init__(*args, **kwargs)

    def _put(self, data: bytes) -> None:
        self.puts += 1
        if self.rows >= self.after:
            raise OSError(errno.EIO, os.strerror(errno.EIO))
        super()._put(data)


def assert_log_error_stop(outcome: RunOutcome, writer: BrokenDiskWriter, path: Path) -> None:
    """A log write error (not a full disk): the safe stop with the cause, the log cut at the
    failure, and nothing kept per row after it (the loop stopped; the stop's rows are tried
    once each and dropped)."""
    assert outcome.reason == "log write failed: [Errno 5] Input/output error", outcome.reason
    assert outcome.log_error == outcome.reason and not outcome.warnings
    assert outcome.ramped and outcome.disabled, outcome.stop_problem
    assert read_rig_log(path, include_stop=True).t.size == writer.after  # nothing after it
    n_ramp = round(SafetyLimits().ramp_s * 100.0)
    # the header, the rows, the failed row (and the reserve's retry), the ramp, the disable
    assert writer.puts <= 1 + writer.after + 2 + n_ramp + 1


def test_a_log_write_error_stops_safely_and_the_ramp_goes_on(
    tmp_path: Path, rigs: list[VirtualRig], monkeypatch: pytest.MonkeyPatch
) -> None:
    made: list[BrokenDiskWriter] = []

    def writer(path: Path, labels: Any, meta: Any) -> RigLogWriter:
        made.append(BrokenDiskWriter(path, labels, meta, after=120))
        return made[-1]

    import test_virtual_rig

    monkeypatch.setattr(test_virtual_rig, "RigLogWriter", writer)
    outcome, rig, path = run_virtual(tmp_path, rigs, duration=3.0)
    COUNTS["log write error"] = COUNTS.get("log write error", 0) + 1
    assert_log_error_stop(outcome, made[0], path)
    assert not device_enabled(rig)
    assert outcome.timing.cycles < 300  # it stopped at the failure, not at the end


@pytest.mark.parametrize("reserve", [True, False])
def test_full_disk_stops_safely_and_the_ramp_goes_on(
    tmp_path: Path, rigs: list[VirtualRig], monkeypatch: pytest.MonkeyPatch, reserve: bool
) -> None:
    made: list[RigLogWriter] = []

    def writer(path: Path, labels: Any, meta: Any) -> RigLogWriter:
        w = FullDiskWriter(path, labels, meta, room=60_000, reserve_bytes=32768 if reserve else 0)
        made.append(w)
        return w

    import test_virtual_rig

    monkeypatch.setattr(test_virtual_rig, "RigLogWriter", writer)
    outcome, rig, path = run_virtual(tmp_path, rigs, duration=3.0)
    assert outcome.reason == "log write failed: [Errno 28] No space left on device"
    assert outcome.log_error == outcome.reason
    assert outcome.ramped and outcome.disabled and not device_enabled(rig)
    assert outcome.link is not None and outcome.link.requests >= outcome.cycles
    COUNTS["disk full"] = COUNTS.get("disk full", 0) + 1
    if reserve:  # the reserve took the stop: the log holds it, after a cut row
        assert_safe_stop(outcome, rig, path, "No space left", "disk full (reserve)")
        assert not (tmp_path / "log.csv.reserve").exists()
    else:  # the ramp went on without the log; what the log holds still reads
        assert read_rig_log(path).t.size >= 100
        assert not stop_rows(path)


def test_sigterm_and_sighup_are_handled_as_ctrl_c(tmp_path: Path, rigs: list[VirtualRig]) -> None:
    for sig in (signal.SIGTERM, signal.SIGHUP):

        def setup(loop: RigLoop, rig: VirtualRig, sig: int = sig) -> None:
            def hook(lp: RigLoop, t: float) -> None:
                if abs(t - 0.9) < 1e-9:
                    os.kill(os.getpid(), sig)

            loop.on_cycle = hook

        with stop_signals():
            outcome, rig, path = run_virtual(tmp_path, rigs, duration=1.5, setup=setup)
        assert outcome.interrupted_by == sig
        assert_safe_stop(outcome, rig, path, f"interrupted ({signal.Signals(sig).name})",
                         f"signal {signal.Signals(sig).name}")  # fmt: skip
        c = read_rig_log(path, include_stop=True)
        assert c.t.size - read_rig_log(path).t.size == 21  # 20 ramp rows and the disable row


def test_unplug_logs_the_stop_and_the_device_watchdog_disables(
    tmp_path: Path, rigs: list[VirtualRig]
) -> None:
    def setup(loop: RigLoop, rig: VirtualRig) -> None:
        def hook(lp: RigLoop, t: float) -> None:
            if t >= 0.6 and rig.emulator.unplugged_at is None:
                rig.emulator.unplug()

        loop.on_cycle = hook

    # On a loaded machine the real-time renderer can fall behind by more than the default
    # 0.5 s marker timeout before the unplug at 0.6 s: this test is about the unplug.
    limits = SafetyLimits(lost_marker_timeout_s=5.0)
    outcome, rig, path = run_virtual(tmp_path, rigs, clock=RealTimeClock(), duration=1.5,
                                     setup=setup, link=LINK_RT, limits=limits)  # fmt: skip
    COUNTS["unplug"] = COUNTS.get("unplug", 0) + 1
    assert outcome.reason.startswith("device error") and not outcome.disabled
    assert "link is closed" in outcome.stop_problem
    events = stop_rows(path)
    assert events[0][2].startswith(f"safe stop: {outcome.reason}")
    assert events[-1][2].startswith("motors_disabled_confirmed=false: ")
    assert "device watchdog is relied on" in events[-1][2]
    # The board, cut off, runs its firmware on: past its watchdog it is disabled.
    board, emu = rig.emulator._board, rig.emulator
    assert emu.unplugged_at is not None
    board.step(emu.unplugged_at + emu.config.watchdog_s + 0.01)
    assert board.flags & StatusFlag.WATCHDOG and not board.flags & StatusFlag.ENABLED


def test_stalled_device_is_left_to_its_watchdog_which_disables(
    tmp_path: Path, rigs: list[VirtualRig]
) -> None:
    faults = Faults()
    # a watchdog of 2 s and retries within 1 s: a loaded machine can hold the emulator's thread
    # for more than the 0.25 s of LINK_RT, and that would end the run before the stall
    emu = EmulatorConfig(stepper=StepperConfig(), boot_delay_s=0.05, watchdog_s=2.0)
    link = LinkConfig(reply_timeout_s=0.005, retries=200, retry_budget_s=1.0)
    stalled_at: list[float] = []

    def setup(loop: RigLoop, rig: VirtualRig) -> None:
        def hook(lp: RigLoop, t: float) -> None:
            if t >= 0.5 and not faults.stalled:
                faults.stalled = True
                stalled_at.append(time.monotonic())

        loop.on_cycle = hook

    outcome, rig, path = run_virtual(tmp_path, rigs, duration=1.5, faults=faults,
                                     link=link, setup=setup, emulator=emu)  # fmt: skip
    COUNTS["stall"] = COUNTS.get("stall", 0) + 1
    assert "no reply" in outcome.reason and not outcome.disabled and not outcome.ramped
    assert "the disable failed" in outcome.stop_problem
    events = stop_rows(path)
    assert events[0][2].startswith(f"safe stop: {outcome.reason}")
    assert events[-1][2].startswith("motors_disabled_confirmed=false: ")
    deadline = stalled_at[0] + emu.watchdog_s + 5.0  # the device's watchdog, not the host
    while not rig.emulator.status().flags & StatusFlag.WATCHDOG and time.monotonic() < deadline:
        time.sleep(0.01)
    assert rig.emulator.status().flags & StatusFlag.WATCHDOG and not device_enabled(rig)


@pytest.mark.parametrize(("kind", "p"), [("garbage", 0.01), ("drop", 0.01)])
def test_one_percent_lost_bytes_complete_the_run_with_retries(
    tmp_path: Path, rigs: list[VirtualRig], kind: str, p: float
) -> None:
    faults = Faults(**{f"{kind}_probability": p})  # type: ignore[arg-type]
    outcome, rig, path = run_virtual(tmp_path, rigs, duration=2.5, faults=faults,
                                     link=LINK_FAST, controller="robust")  # fmt: skip
    COUNTS[f"{kind} 1 %"] = COUNTS.get(f"{kind} 1 %", 0) + 1
    assert outcome.completed, outcome.reason
    assert outcome.disabled and not device_enabled(rig)
    assert outcome.link is not None and outcome.link.retries > 20
    assert outcome.link.failed_requests == 0
    logged = sum(int(e[2].split("link retries ")[1].split(";")[0])
                 for e in read_rig_log_events(path) if "link retries" in e[2])  # fmt: skip
    assert 0 < logged <= outcome.link.retries  # those of the cycles (not the handshake's)


def test_five_percent_garbage_ends_with_the_motors_disabled(
    tmp_path: Path, rigs: list[VirtualRig]
) -> None:
    """About one exchange in 30 gets through: the run stops, and the motors end disabled,
    by the host's DISABLE or (if even that is lost) by the device's watchdog."""
    faults = Faults(garbage_probability=0.05)
    outcome, rig, path = run_virtual(tmp_path, rigs, clock=RealTimeClock(), duration=2.0,
                                     faults=faults, link=LINK_RT, controller="robust")  # fmt: skip
    COUNTS["garbage 5 %"] = COUNTS.get("garbage 5 %", 0) + 1
    events = stop_rows(path)
    assert events[-1][2] in ("motors disabled: confirmed by the device",) or events[-1][
        2
    ].startswith("motors_disabled_confirmed=false")
    if not outcome.completed:
        assert events[0][2].startswith(f"safe stop: {outcome.reason}")
    deadline = time.monotonic() + 2.0
    while device_enabled(rig) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert not device_enabled(rig)
    assert outcome.disabled == (events[-1][2] == "motors disabled: confirmed by the device")


def test_report_from_running_statistics_equals_the_log_read_back(
    tmp_path: Path, rigs: list[VirtualRig]
) -> None:
    outcome, _, path = run_virtual(tmp_path, rigs, duration=2.5)
    assert outcome.metrics is not None
    stream, whole = outcome.metrics.as_dict(), compute_metrics(read_rig_log(path)).as_dict()
    assert stream["settling_time_to_final_s"] is None  # needs the whole run: not streamed
    for key, value in whole.items():
        if key == "settling_time_to_final_s":
            continue
        if key.startswith("solve_time"):  # percentiles from the histogram: to 0.05 %
            assert stream[key] == pytest.approx(value, rel=1e-3)
        elif isinstance(value, float):
            assert stream[key] == pytest.approx(value, rel=1e-6, abs=1e-8), key  # 9 digits
        else:
            assert stream[key] == value, key


def test_running_statistics_take_the_same_memory_for_ten_times_the_rows() -> None:
    labels = (1, 2, 5, 4)
    cols = log_columns(labels)
    row: list[object] = [0.0] * len(cols)
    row[cols.index("flags")] = rig_log.FLAG_OUTER
    rng = np.random.default_rng(0)

    def peak(n: int) -> int:
        xs = rng.random(n).tolist()
        tracemalloc.start()
        m, timing = RunMetrics(cols, labels, 0.5), TimingStats(0.01)
        for k, x in enumerate(xs):
            row[0], row[cols.index("alpha")], row[cols.index("solve_us")] = k * 0.01, x, 30 * x
            m.add(row)
            timing.add(k * 0.01, 1e-4 * x, 1e-3 * x)
        m.metrics()
        out = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        return out

    small, large = peak(2_000), peak(50_000)
    assert large < small + 16_384  # the same fixed histograms, nothing per row


def test_log_is_synced_on_a_timer_with_no_rows_written(tmp_path: Path) -> None:
    log = RigLogWriter(tmp_path / "l.csv", (1, 2, 5, 4), {}, fsync_s=0.02)
    log.write([0.0] * (len(log.columns) - 1) + ["one row"])
    synced = log.syncs
    deadline = time.monotonic() + 10.0
    while log.syncs < synced + 3 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert log.syncs >= synced + 3 and log.rows == 1  # synced three more times, no rows
    log.close()


def test_events_with_commas_and_quotes_are_quoted_and_read_back(tmp_path: Path) -> None:
    path = tmp_path / "l.csv"
    log = RigLogWriter(path, (1, 2, 5, 4), {})
    text = 'safe stop: tracker failed: ValueError: bad "frame", 3 markers, 0 valid'
    for k, event in enumerate(("", text)):
        log.write([k * 0.01] + [0.0] * (len(log.columns) - 2) + [event])
    log.close()
    with path.open("a") as fh:  # an older log's unquoted event with commas
        fh.write(",".join(["0.02"] + ["0"] * (len(log.columns) - 2)) + ",stop: a, b, c\n")
    assert [e[2] for e in read_rig_log_events(path)] == [text, "stop: a, b, c"]
    assert read_rig_log(path, include_stop=True).t.size == 3
