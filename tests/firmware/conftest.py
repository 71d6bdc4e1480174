"""Firmware in the loop: the real sketch, compiled for the Uno and the Mega, run under simavr.

``firmware/Makefile`` builds the sketch against Debian's Arduino AVR core and the harness
``firmware/sim/softwrist_sim.c`` (C against libsimavr) into a cache directory outside the
repository. The harness bridges the simulated UART to a pseudo-terminal that ``SerialLink``
opens like ``/dev/ttyACM0`` (the board resets on open, as an Uno does) and logs every rising
edge of the STEP pins with the DIR and ENABLE levels: the steps the drivers would really take,
the independent truth the firmware's reported positions are checked against.

Every test here is skipped, with the reason, where avr-gcc, the Arduino core or simavr is missing.
"""

from __future__ import annotations

import hashlib
import os
import select
import shutil
import subprocess
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
FIRMWARE = REPO / "firmware"
MCUS = {"uno": "atmega328p", "mega": "atmega2560"}
CPU_HZ = 16e6
_TOOLS = ("make", "cc", "avr-gcc", "avr-g++", "avr-ar")
_FILES = {
    "libsimavr-dev": Path("/usr/include/simavr/sim_avr.h"),
    "arduino-core-avr": Path("/usr/share/arduino/hardware/arduino/avr/cores/arduino/Arduino.h"),
    "avr-libc": Path("/usr/lib/avr/include/avr/io.h"),
}


def missing_tools() -> str | None:
    """Why the firmware cannot be built and simulated here, or None."""
    absent = [tool for tool in _TOOLS if shutil.which(tool) is None]
    absent += [package for package, path in _FILES.items() if not path.exists()]
    return f"firmware-in-the-loop needs {', '.join(absent)} (see .ci/run)" if absent else None


@pytest.fixture(scope="session")
def firmware_build() -> Path:
    """The build directory with ``uno/`` and ``mega/softwrist_stepper.elf`` and the harness."""
    reason = missing_tools()
    if reason is not None:
        pytest.skip(reason)
    key = hashlib.sha1(str(REPO).encode()).hexdigest()[:10]
    build = Path(tempfile.gettempdir()) / f"softwrist-fw-{os.getuid()}" / key
    done = subprocess.run(
        ["make", "-s", "-C", str(FIRMWARE), f"BUILD={build}", "uno", "mega", "sim"],
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        pytest.fail(f"firmware build failed:\n{done.stdout}{done.stderr}")
    return build


@dataclass(frozen=True)
class Pulse:
    """A rising edge on a STEP pin: simulated CPU cycle, motor 0..3, +1/-1, driver energised."""

    cycle: int
    motor: int
    step: int
    enabled: bool


class SimBoard:
    """The compiled sketch running under the simavr harness, its UART on a pty.

    Parameters
    ----------
    build : Path
        The :func:`firmware_build` directory.
    board : str
        ``"uno"`` or ``"mega"``.
    events : Path
        File the harness writes its event lines to.
    boot_ms : int
        Wall time the board is held in reset after the port is opened (bytes are lost), ms.
    """

    def __init__(self, build: Path, board: str, events: Path, boot_ms: int = 50) -> None:
        self.board, self.events = board, events
        elf = build / board / "softwrist_stepper.elf"
        command = [str(build / "softwrist_sim"), "-b", str(boot_ms), "-e", str(events)]
        self._proc = subprocess.Popen(
            [*command, MCUS[board], str(elf)], stdout=subprocess.PIPE, stderr=subprocess.PIPE
        )
        self.port = self._read_port(time.monotonic() + 10.0)

    def _read_port(self, deadline: float) -> str:
        assert self._proc.stdout is not None
        fd, out = self._proc.stdout.fileno(), b""
        while True:
            for line in out.decode(errors="replace").split("\n")[:-1]:
                if line.startswith("PTY "):
                    return line.split()[1]
            ready, _, _ = select.select([fd], [], [], max(deadline - time.monotonic(), 0.0))
            chunk = os.read(fd, 4096) if ready else b""
            if not chunk:
                self.stop()
                raise RuntimeError(f"simavr harness did not start: {out!r}")
            out += chunk

    def _lines(self) -> list[list[str]]:
        lines = [line.split() for line in self.events.read_text().splitlines()]
        return [parts for parts in lines if parts]

    def _since_reset(self) -> list[list[str]]:
        lines = self._lines()
        starts = [k for k, parts in enumerate(lines) if parts[0] == "R"]
        return lines[starts[-1] :] if starts else []

    @property
    def resets(self) -> int:
        """How often the sketch has started (once per opening of the port)."""
        return sum(1 for parts in self._lines() if parts[0] == "R")

    def pulses(self) -> list[Pulse]:
        """Every STEP pulse since the last reset, in order."""
        return [
            Pulse(int(p[1]), int(p[2]), 1 if p[3] == "1" else -1, p[4] == "0")
            for p in self._since_reset()
            if p[0] == "S"
        ]

    def steps_taken(self) -> tuple[int, int, int, int]:
        """Net steps the energised drivers took since the last reset, per motor."""
        net = [0, 0, 0, 0]
        for pulse in self.pulses():
            net[pulse.motor] += pulse.step if pulse.enabled else 0
        return (net[0], net[1], net[2], net[3])

    def line_cycles(self) -> list[int]:
        """Simulated cycle at which each line the sketch sent left its UART, since the reset."""
        return [int(p[1]) for p in self._since_reset() if p[0] == "L"]

    def enable_levels(self) -> list[tuple[int, int]]:
        """Changes of the ENABLE pin (active low) since the last reset: (cycle, level)."""
        return [(int(p[1]), int(p[2])) for p in self._since_reset() if p[0] == "E"]

    def sim_seconds(self) -> float:
        """Simulated time at the harness's last pacing mark (marks are 0.2 s of wall apart), s."""
        marks = [int(p[1]) for p in self._lines() if p[0] == "T"]
        return marks[-1] / CPU_HZ if marks else 0.0

    def real_time_factor(self) -> float:
        """Simulated seconds per wall second over the run so far."""
        marks = [(int(p[1]), int(p[2])) for p in self._lines() if p[0] == "T"]
        (c0, w0), (c1, w1) = marks[1], marks[-1]
        return (c1 - c0) / CPU_HZ / ((w1 - w0) * 1e-9)

    def wait_sim(self, seconds: float, timeout_s: float = 30.0) -> None:
        """Sleep until at least ``seconds`` of simulated time have passed."""
        start, deadline = self.sim_seconds(), time.monotonic() + timeout_s
        while self.sim_seconds() < start + seconds + 0.2:  # + one mark interval
            if time.monotonic() > deadline:
                raise AssertionError("the simulation stalled")
            time.sleep(0.05)

    def stop(self) -> None:
        """Terminate the harness and wait for it (idempotent)."""
        if self._proc.poll() is None:
            self._proc.terminate()
            try:
                self._proc.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
        for pipe in (self._proc.stdout, self._proc.stderr):
            if pipe is not None:
                pipe.close()


MakeBoard = Callable[..., SimBoard]


@pytest.fixture(params=sorted(MCUS))
def board_name(request: pytest.FixtureRequest) -> str:
    """Each test runs on the Uno and on the Mega."""
    return str(request.param)


@pytest.fixture
def make_board(firmware_build: Path, tmp_path: Path) -> Iterator[MakeBoard]:
    """Start simulated boards; all are stopped at the end of the test."""
    boards: list[SimBoard] = []

    def make(board: str, **options: int) -> SimBoard:
        sim = SimBoard(firmware_build, board, tmp_path / f"events-{len(boards)}.txt", **options)
        boards.append(sim)
        return sim

    yield make
    for sim in boards:
        sim.stop()
