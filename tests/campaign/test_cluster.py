"""Campaigns on a real Dask cluster: every run exactly once, through a killed worker and a
killed client, with the same results whatever the number of workers."""

from __future__ import annotations

import signal
import subprocess
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
from campaign_helpers import Cluster, softwrist, start_worker, wait_for_workers
from distributed import Client

from softwrist.campaign.results import TIMED_COLUMNS, read_results
from softwrist.campaign.runs import execute_run
from softwrist.campaign.sampling import iter_runs
from softwrist.campaign.spec import load_spec


def rows_by_id(folder: Path) -> dict[str, dict[str, Any]]:
    """Every row of a campaign, keyed by run id, without the measured clocks."""
    rows = read_results(folder / "runs").to_pylist()
    return {r["run_id"]: {k: v for k, v in r.items() if k not in TIMED_COLUMNS} for r in rows}


def raw_ids(folder: Path) -> Counter[str]:
    """How often each run id appears over all part files (no de-duplication)."""
    ids: Counter[str] = Counter()
    for part in (folder / "runs").glob("part-*.parquet"):
        ids.update(pq.read_table(part, columns=["run_id"]).column(0).to_pylist())
    return ids


def wait_for_parts(folder: Path, proc: subprocess.Popen[str], n: int = 1) -> None:
    for _ in range(3000):
        if len(list((folder / "runs").glob("part-*.parquet"))) >= n:
            return
        assert proc.poll() is None, proc.communicate()
        try:
            proc.wait(timeout=0.05)
        except subprocess.TimeoutExpired:
            pass
    raise AssertionError("no results were written")


def start_campaign(spec: Path, out: Path, address: str, *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "softwrist.cli.main", "campaign", str(spec), "--out", str(out),
         "--scheduler", address, "--no-progress", *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip


def test_clean_run_has_every_run_once_with_the_in_process_results(
    clean_run: Path, tiny_spec: Path
) -> None:
    spec = load_spec(tiny_spec)
    runs = list(iter_runs(spec))
    assert spec.n_runs == len(runs) == 2 * 3 * 2
    assert raw_ids(clean_run) == Counter(r.run_id for r in runs)
    rows = rows_by_id(clean_run)
    assert all(r["status"] == "ok" and not r["diverged"] for r in rows.values())
    for run in runs[:2]:  # a worker's row equals the same run simulated here
        here = {k: v for k, v in execute_run(run).items() if k not in TIMED_COLUMNS}
        assert rows[run.run_id] == here


def test_a_worker_killed_mid_campaign_loses_nothing(
    dask_cluster: Cluster, clean_run: Path, tiny_spec: Path, tmp_path: Path
) -> None:
    out = tmp_path / "killed"
    proc = start_campaign(tiny_spec, out, dask_cluster.address)
    wait_for_parts(out, proc)
    with Client(dask_cluster.address, timeout="30s") as client:
        names = {a: w["name"] for a, w in client.scheduler_info()["workers"].items()}
        busy = {names[a]: keys for a, keys in client.processing().items() if keys}
    victim = sorted(busy)[0]
    in_flight = busy[victim]
    dask_cluster.workers[victim].send_signal(signal.SIGKILL)
    dask_cluster.workers[victim].wait()
    _, stderr = proc.communicate(timeout=600)
    # a fresh worker for the tests that follow
    dask_cluster.workers[victim] = start_worker(
        dask_cluster.scheduler_file, victim, tmp_path / "w.log"
    )
    wait_for_workers(dask_cluster.address, 2)
    assert proc.returncode == 0, stderr
    assert in_flight, "the killed worker had no run in flight"
    ids = raw_ids(out)
    assert set(ids.values()) == {1} and set(ids) == set(rows_by_id(clean_run))
    for key in in_flight:
        assert ids[str(key).removeprefix("run-")] == 1
    assert rows_by_id(out) == rows_by_id(clean_run)


def test_a_killed_client_loses_only_unwritten_runs_and_resumes(
    dask_cluster: Cluster, clean_run: Path, tiny_spec: Path, tmp_path: Path
) -> None:
    out = tmp_path / "resumed"
    proc = start_campaign(tiny_spec, out, dask_cluster.address)
    wait_for_parts(out, proc)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    before = raw_ids(out)
    assert 1 <= len(before) < 12 and set(before.values()) == {1}
    res = softwrist("campaign", str(tiny_spec), "--out", str(out), "--scheduler",
                    dask_cluster.address, "--resume", "--no-progress")  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert f"{len(before)} already done, {12 - len(before)} written" in res.stdout
    ids = raw_ids(out)
    assert set(ids.values()) == {1} and rows_by_id(out) == rows_by_id(clean_run)


def test_one_local_worker_gives_the_same_results_as_two(
    clean_run: Path, tiny_spec: Path, tmp_path: Path
) -> None:
    out = tmp_path / "local"
    res = softwrist(
        "campaign", str(tiny_spec), "--out", str(out), "--workers", "1", "--no-progress"
    )
    assert res.returncode == 0, res.stderr
    assert rows_by_id(out) == rows_by_id(clean_run)


def test_an_unreachable_scheduler_is_a_one_line_runtime_failure(
    tiny_spec: Path, tmp_path: Path
) -> None:
    res = softwrist("campaign", str(tiny_spec), "--out", str(tmp_path / "x"), "--scheduler",
                    "tcp://127.0.0.1:9", "--no-progress")  # fmt: skip
    assert res.returncode == 1
    assert res.stderr.count("\n") == 1 and "cannot connect" in res.stderr
