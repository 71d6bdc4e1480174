"""Helpers of the campaign tests: Dask processes on loopback, the command line, a tiny spec."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

DASK = str(Path(sys.executable).parent / "dask")

#: Ten 0.5 s runs on the ideal rig loop: five plants x two motions, the default design.
TINY_SPEC = """\
name = "tiny"
seed = 7
preset = "ideal"
duration_s = 0.5
designs = ["robust"]
motions = ["ulnar", { motion = "flexion", gamma_deg = 80.0 }]
[grid]
stiffness_scale = [0.8, 1.2]
[distributions]
damping_ratio = { uniform = [0.0, 0.2] }
[sample]
method = "sobol"
n = 3
"""


@dataclass
class Cluster:
    """A scheduler address and the worker processes (so a test can kill one)."""

    address: str
    scheduler: subprocess.Popen[bytes]
    scheduler_file: Path
    workers: dict[str, subprocess.Popen[bytes]] = field(default_factory=dict)


def _wait_for_file(path: Path, proc: subprocess.Popen[bytes]) -> dict:
    for _ in range(600):
        if path.exists() and path.stat().st_size:
            try:
                return json.loads(path.read_text())
            except json.JSONDecodeError:
                pass
        if proc.poll() is not None:
            raise RuntimeError(f"dask scheduler exited with {proc.returncode}")
        try:
            proc.wait(timeout=0.1)
        except subprocess.TimeoutExpired:
            pass
    raise RuntimeError("dask scheduler did not start")


def start_scheduler(d: Path) -> tuple[subprocess.Popen[bytes], Path]:
    """A plain-TCP ``dask scheduler`` on 127.0.0.1 at a free port; (process, scheduler file)."""
    sfile = d / "scheduler.json"
    sched = subprocess.Popen(
        [DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
         "--scheduler-file", str(sfile)],
        stdout=(d / "scheduler.log").open("wb"), stderr=subprocess.STDOUT,
    )  # fmt: skip
    return sched, sfile


def start_worker(scheduler_file: Path, name: str, log: Path) -> subprocess.Popen[bytes]:
    """A single-threaded ``dask worker`` without a nanny (so SIGKILL kills the worker)."""
    return subprocess.Popen(
        [DASK, "worker", "--scheduler-file", str(scheduler_file), "--host", "127.0.0.1",
         "--nworkers", "1", "--nthreads", "1", "--no-nanny", "--no-dashboard", "--name", name],
        stdout=log.open("wb"), stderr=subprocess.STDOUT, env={**os.environ, "OMP_NUM_THREADS": "1"},
    )  # fmt: skip


def wait_for_workers(address: str, n: int) -> None:
    """Block until ``n`` workers are connected to the scheduler."""
    from distributed import Client

    with Client(address, timeout="30s") as client:
        client.wait_for_workers(n, timeout=120)


def softwrist(*args: str) -> subprocess.CompletedProcess[str]:
    """Run the ``softwrist`` command line in a new process."""
    return subprocess.run(
        [sys.executable, "-m", "softwrist.cli.main", *args],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
