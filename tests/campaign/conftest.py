"""A real Dask cluster on loopback (``dask scheduler`` + two ``dask worker`` processes) and a
tiny campaign spec of short runs."""

from __future__ import annotations

import signal
from collections.abc import Iterator
from pathlib import Path

import pytest
from campaign_helpers import (
    TINY_SPEC,
    Cluster,
    _wait_for_file,
    softwrist,
    start_scheduler,
    start_worker,
    wait_for_workers,
)


@pytest.fixture(scope="session")
def dask_cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Cluster]:
    """A scheduler on 127.0.0.1 at a free port and two single-thread workers."""
    d = tmp_path_factory.mktemp("dask")
    sched, sfile = start_scheduler(d)
    cluster = Cluster("", sched, sfile)
    try:
        cluster.address = _wait_for_file(sfile, sched)["address"]
        cluster.workers = {f"w{i}": start_worker(sfile, f"w{i}", d / f"w{i}.log") for i in range(2)}
        wait_for_workers(cluster.address, 2)
        yield cluster
    finally:
        for p in [*cluster.workers.values(), sched]:
            if p.poll() is None:
                p.send_signal(signal.SIGKILL)
            p.wait()


@pytest.fixture(scope="session")
def tiny_spec(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("spec") / "tiny.toml"
    path.write_text(TINY_SPEC)
    return path


@pytest.fixture(scope="session")
def clean_run(
    dask_cluster: Cluster, tiny_spec: Path, tmp_path_factory: pytest.TempPathFactory
) -> Path:
    """The tiny campaign run once, undisturbed, on the two-worker cluster."""
    out = tmp_path_factory.mktemp("clean") / "campaign"
    res = softwrist("campaign", str(tiny_spec), "--out", str(out), "--scheduler",
                    dask_cluster.address, "--no-progress")  # fmt: skip
    assert res.returncode == 0, res.stderr
    return out
