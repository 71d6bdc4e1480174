"""Fault injection through ``softwrist run``: signals, a full disk, a failing controller, a
target beyond the bending limit. Each ends with one line on stderr, a non-zero status, the stop
and its cause in the log, and the disable confirmed by the device (the log's last row records
the device's reply to DISABLE; the timing file ``motors_disabled_confirmed``)."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import statistics
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from test_run_cli import messages, softwrist

from softwrist.io import rig_log
from softwrist.io.rig_log import read_rig_log, read_rig_log_events

SOFTWRIST = [sys.executable, "-m", "softwrist.cli.main"]


def stop_events(log: Path) -> list[str]:
    return [e[2] for e in read_rig_log_events(log) if e[1] & rig_log.FLAG_STOPPING]


PATIENT_BOARD = """
import sys
from softwrist.cli import run
from softwrist.cli.main import main
from softwrist.hardware.emulator import EmulatorConfig
board = run.OnboardVirtualRig
def patient(plant, *args, **kwargs):
    cfg = EmulatorConfig(stepper=plant.stepper, boot_delay_s=0.05, watchdog_s=5.0)
    return board(plant, *args, emulator_config=cfg, **kwargs)
run.OnboardVirtualRig = patient
sys.exit(main(sys.argv[1:]))
"""  # ``softwrist`` whose emulated board has a watchdog of 5 s


def start_run(log: Path, *, onboard: bool = False, duration: float = 600) -> subprocess.Popen[str]:
    """A long virtual run: ``--fast``, in simulated time, so the load of the machine cannot end
    it before the signal does; or ``--onboard`` (real time only) with a marker timeout and a
    board watchdog (:data:`PATIENT_BOARD`) that a loaded machine's renderer and scheduler cannot
    trip: these runs are about how they end."""
    how = ([sys.executable, "-c", PATIENT_BOARD, "run", "--virtual", "--onboard",
            "--lost-marker-timeout", "30"] if onboard else [*SOFTWRIST, "run", "--virtual",
            "--fast"])  # fmt: skip
    return subprocess.Popen(
        [*how, "--duration", f"{duration:g}", "--log", str(log)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def wait_for_rows(log: Path, proc: subprocess.Popen[str], rows: int) -> None:
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if log.exists() and log.read_text().count("\n") >= rows + 2:
            return
        time.sleep(0.05)
    raise AssertionError(f"the run did not get to {rows} rows: {proc.communicate()}")


@pytest.mark.parametrize("onboard", [False, True])
@pytest.mark.parametrize(("sig", "status"), [(signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_sigterm_and_sighup_mid_run_stop_safely(
    tmp_path: Path, sig: int, status: int, onboard: bool
) -> None:
    log = tmp_path / "run.csv"
    proc = start_run(log, onboard=onboard)
    wait_for_rows(log, proc, 60)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    err = messages(err)
    name = signal.Signals(sig).name
    assert proc.returncode == status, err
    expected = f"softwrist run: safe stop: interrupted ({name}); motors disabled (confirmed "
    assert err == expected + "by the device)\n"
    events = stop_events(log)
    assert events[0].startswith(f"safe stop: interrupted ({name})")
    assert events[-1] == "motors disabled: confirmed by the device"
    assert read_rig_log(log, include_stop=True).t.size - read_rig_log(log).t.size == 21
    timing = json.loads(log.with_suffix(".timing.json").read_text())
    assert timing["reason"] == f"interrupted ({name})"
    assert timing["motors_disabled_confirmed"] is True and timing["ramp_completed"] is True
    assert "deadline misses" in out


def _wait_until_loading_numpy(proc: subprocess.Popen[str]) -> None:
    """Until the child maps numpy's core (it is loading the commands, inside ``main``): before
    that the interpreter itself is starting, where a Ctrl-C is CPython's, not ours."""
    deadline = time.monotonic() + 60
    maps = Path(f"/proc/{proc.pid}/maps")
    while time.monotonic() < deadline and proc.poll() is None:
        with contextlib.suppress(OSError):
            if "_multiarray_umath" in maps.read_text():
                return
        time.sleep(0.005)


def test_ctrl_c_while_starting_is_one_line(tmp_path: Path) -> None:
    for delay in (0.0, 1.5):  # loading the commands, then opening the rig or later
        proc = start_run(tmp_path / "run.csv")
        _wait_until_loading_numpy(proc)
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        try:
            _, err = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:  # seen once at load 12: say where the run was
            proc.kill()
            _, err = proc.communicate()
            raise AssertionError(f"no exit 60 s after Ctrl-C at {delay} s: {err[-3000:]}") from None
        err = messages(err)
        # 130, or killed by SIGINT (a shell shows 130 too): CPython ends that way when the
        # interrupt fell into Python code an extension module ran while being imported.
        assert proc.returncode in (130, -signal.SIGINT), err
        assert err.count("\n") == 1 and "Traceback" not in err and "interrupted" in err


@pytest.fixture
def tiny_disk(tmp_path: Path) -> Iterator[Path]:
    mnt = tmp_path / "disk"
    mnt.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)],
                          capture_output=True, check=False)  # fmt: skip
    if done.returncode != 0:
        pytest.skip(f"cannot mount a 64 KB tmpfs: {done.stderr.decode().strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", str(mnt)], check=False)


def test_full_disk_stops_safely_and_logs_the_stop(
    tiny_disk: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log = tiny_disk / "run.csv"
    status = softwrist(["run", "--virtual", "--fast", "--duration", "5", "--log", str(log)])
    err = messages(capsys.readouterr().err)
    assert status == 1
    assert err.count("\n") == 1 and "No space left on device" in err
    assert "motors disabled (confirmed by the device)" in err
    events = stop_events(log)
    assert events[0].startswith("safe stop: log write failed: [Errno 28] No space left")
    assert events[-1] == "motors disabled: confirmed by the device"
    assert 50 < read_rig_log(log).t.size < 500  # 64 KB less the sidecar: a second of rows


def rss_kib(pid: int) -> int | None:
    """The resident memory of process ``pid`` [KiB] (None once it has gone)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    line = next((x for x in status.splitlines() if x.startswith("VmRSS:")), None)
    return int(line.split()[1]) if line else None


def test_full_disk_stops_the_onboard_run_safely_too(tiny_disk: Path) -> None:
    """The on-board path (real time: the board runs the controller) takes the same safe stop as
    the host's on a log that cannot be written: the ramp and the disable, logged, exit 1, its
    memory flat; it used to record a warning a row, move the wrist to the end with no rows
    and say 'completed'."""
    log = tiny_disk / "run.csv"
    proc = start_run(log, onboard=True, duration=20)
    wait_for_rows(log, proc, 20)
    rss: list[int] = []
    while (kib := rss_kib(proc.pid)) is not None and proc.poll() is None:
        rss.append(kib)
        time.sleep(0.02)
    _, err = proc.communicate(timeout=60)
    err, status = messages(err), proc.returncode
    print(
        f"resident memory from row 20 to the exit: {min(rss)}..{max(rss)} KiB, {len(rss)} "
        f"samples: {rss[:: max(len(rss) // 20, 1)]}"
    )
    # flat: the renderer's frames come and go (+-8 MB), nothing is kept per row or failure
    quarter = max(len(rss) // 4, 1)
    assert (
        len(rss) >= 8
        and statistics.median(rss[-quarter:]) - statistics.median(rss[:quarter]) < 4 * 1024
    )
    assert status == 1
    assert err.count("\n") == 1 and "No space left on device" in err, err
    assert "motors disabled (confirmed by the device)" in err
    events = stop_events(log)
    assert events[0].startswith("safe stop: log write failed: [Errno 28] No space left")
    assert events[-1] == "motors disabled: confirmed by the device"
    rows = read_rig_log(log).t
    assert rows.size > 50 and rows[-1] < 19.0  # stopped when the disk filled, not at the end
    timing = json.loads(log.with_suffix(".timing.json").read_text())
    assert timing["reason"].startswith("log write failed") and not timing["warnings"]
    assert sorted(p.name for p in tiny_disk.iterdir()) == ["run.csv", "run.json",
                                                           "run.timing.json"]  # fmt: skip


def test_the_disk_reserve_holds_its_space_and_frees_it_when_the_run_is_killed(
    tiny_disk: Path,
) -> None:
    """The reserve is disk space the system frees when the process dies: SIGKILL of a real
    run leaves no ``.reserve`` file and the 32 KB come back."""

    def used() -> int:
        st = os.statvfs(tiny_disk)
        return (st.f_blocks - st.f_bfree) * st.f_frsize

    log = tiny_disk / "run.csv"
    before = used()
    proc = start_run(log)
    wait_for_rows(log, proc, 10)
    running, logged = used(), os.path.getsize(log) + os.path.getsize(log.with_suffix(".json"))
    proc.kill()
    proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    after, left = used(), os.path.getsize(log) + os.path.getsize(log.with_suffix(".json"))
    print(f"used: {before} B before, {running} B running ({logged} B of log), {after} B after")
    assert running - before >= 32768 + logged - 4096  # the reserve, beside the log (pages)
    assert after - before <= left + 8192  # the log and its sidecar only: the reserve is freed
    assert sorted(p.name for p in tiny_disk.iterdir()) == ["run.csv", "run.json"]


@pytest.mark.parametrize("onboard", [False, True])
def test_sigkill_leaves_no_reserve_and_a_stale_one_is_removed(
    tmp_path: Path, onboard: bool
) -> None:
    log = tmp_path / "run.csv"
    stale = tmp_path / "run.csv.reserve"  # what an earlier version left when it was killed
    stale.write_bytes(bytes(32768))
    proc = start_run(log, onboard=onboard)
    wait_for_rows(log, proc, 30)
    assert not stale.exists()  # removed when the log was opened
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv", "run.json"]
    assert read_rig_log(log).t.size >= 30  # the rows up to the kill are all there


def test_exception_in_the_controller_stops_safely(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "failing_controller.py").write_text(
        "from softwrist.cli.run_controllers import make_controller\n"
        "def make(**kw):\n"
        "    ctrl = make_controller('paper', kw['model'], kw['gamma'], rate_hz=kw['rate_hz'])\n"
        "    real = ctrl.update\n"
        "    def update(t, frame):\n"
        "        if t >= 1.0:\n"
        "            raise ZeroDivisionError('the controller divided by zero, then more')\n"
        "        return real(t, frame)\n"
        "    ctrl.update = update\n"
        "    return ctrl\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    log = tmp_path / "run.csv"
    status = softwrist(["run", "--virtual", "--fast", "--duration", "3", "--design",
                        "failing_controller:make", "--log", str(log)])  # fmt: skip
    err = messages(capsys.readouterr().err)
    assert status == 1 and err.count("\n") == 1 and "Traceback" not in err
    cause = "controller failed: ZeroDivisionError: the controller divided by zero, then more"
    assert err.startswith(f"softwrist run: safe stop: {cause}; motors disabled")
    assert stop_events(log)[0] == f"safe stop: {cause}"
    timing = json.loads(log.with_suffix(".timing.json").read_text())
    assert timing["reason"] == cause and timing["motors_disabled_confirmed"] is True


def test_target_beyond_the_bending_limit_is_clamped_with_a_warning(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log = tmp_path / "run.csv"
    status = softwrist(["run", "--virtual", "--fast", "--alpha-max", "0.4", "--target", "35deg",
                        "--duration", "3", "--log", str(log)])  # fmt: skip
    err = messages(capsys.readouterr().err)
    assert status == 1
    assert err == ("softwrist run: warning: target 0.6109 rad beyond the bending limit "
                   "0.4000 rad: clamped to 0.3700 rad\n")  # fmt: skip
    r = read_rig_log(log)
    assert abs(r.alpha_ref[-1] - 0.37) < 1e-9 and abs(r.alpha[-1] - 0.37) < 0.01
    timing = json.loads(log.with_suffix(".timing.json").read_text())
    assert timing["reason"] == "completed" and timing["warnings"]
    assert os.path.getsize(log) > 0


def test_ctrl_c_while_the_report_is_written_exits_130_with_the_log_whole(tmp_path: Path) -> None:
    """A real SIGINT at a moment the test holds: LOG.timing.json is a FIFO, so the report, past
    its timing table (read from the unbuffered stdout), waits in opening it until the test
    reads it. The run had completed: the log is whole, the sidecar gets the outcome, and the
    exit status is 130 with one line (it was killed by SIGINT, -2, or exited 0)."""
    log = tmp_path / "run.csv"
    fifo = log.with_suffix(".timing.json")
    os.mkfifo(fifo)
    proc = subprocess.Popen(
        [*SOFTWRIST, "run", "--virtual", "--fast", "--duration", "1", "--log", str(log)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )  # fmt: skip
    assert proc.stdout is not None
    table = [proc.stdout.readline()]
    assert table[0].startswith("timing:"), (table, proc.communicate())
    proc.send_signal(signal.SIGINT)  # the report is between its table and the timing file
    with fifo.open() as fh:  # lets the report go on
        timing = json.loads(fh.read())
    out, err = proc.communicate(timeout=120)
    err = messages(err)
    assert proc.returncode == 130, err
    assert err == (
        "softwrist run: completed; interrupted (Ctrl-C) while the report was written; the log "
        "and its sidecar are complete\n"
    )
    assert timing["reason"] == "completed" and timing["motors_disabled_confirmed"] is True
    side = json.loads(log.with_suffix(".json").read_text())
    assert side["outcome"]["reason"] == "completed" and side["outcome"]["ramp_completed"]
    assert "tracking RMSE" in out  # the rest of the report was printed
    assert read_rig_log(log).t.size == 100  # 1 s at 100 Hz, every row
    assert stop_events(log)[-1] == "motors disabled: confirmed by the device"


#: ``softwrist run`` as a program, held at a moment of its shutdown the test chooses: in an exit
#: handler registered after the command (HOLD=atexit: it waits on the FIFO argv[1]), or in the
#: module teardown that follows the exit handlers (HOLD=teardown: a global's __del__, run
#: after Python has put SIGINT back to its default action).
_HELD_PROGRAM = """
import atexit, os, sys, time
from softwrist.cli.main import main

class Hold:
    def __del__(self):
        os.write(1, b"teardown\\n")
        time.sleep(60)

def wait(path=sys.argv.pop(1)):
    os.write(1, b"atexit\\n")
    open(path).read()

if os.environ["HOLD"] == "teardown":
    hold = Hold()
status = main()
if os.environ["HOLD"] == "atexit":
    atexit.register(wait)
sys.exit(status)
"""


@pytest.mark.parametrize("hold", ["atexit", "teardown"])
def test_ctrl_c_in_the_shutdown_after_the_report_exits_130_not_killed(
    tmp_path: Path, hold: str
) -> None:
    """A Ctrl-C while the exit handlers run ends the process with 130 (it was 0: Python
    ignored the KeyboardInterrupt there); the module teardown, where SIGINT used to kill the
    process (-2), is never reached: the program ends after its exit handlers."""
    script, fifo = tmp_path / "held.py", tmp_path / "hold"
    script.write_text(_HELD_PROGRAM)
    os.mkfifo(fifo)
    proc = subprocess.Popen(
        [sys.executable, str(script), str(fifo), "run", "--virtual", "--fast", "--duration",
         "0.3", "--log", str(tmp_path / "run.csv")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1", "HOLD": hold},
    )  # fmt: skip
    assert proc.stdout is not None
    lines = []
    for line in proc.stdout:
        lines.append(line)
        if line in ("atexit\n", "teardown\n"):
            proc.send_signal(signal.SIGINT)
            break
    _, err = proc.communicate(timeout=120)
    assert any(line.startswith("frames:") for line in lines), lines  # the whole report
    if hold == "atexit":
        assert lines[-1] == "atexit\n" and proc.returncode == 130, (proc.returncode, err)
    else:
        assert "teardown\n" not in lines and proc.returncode == 0, (proc.returncode, err)
    assert messages(err) == ""
