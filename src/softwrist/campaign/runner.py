"""Run a campaign on Dask: a local cluster by default, or an existing scheduler.

The client submits runs in a bounded window (at most ``max_in_flight`` tasks at once, taken
lazily from :func:`~softwrist.campaign.sampling.iter_runs`), writes each finished row through a
:class:`~softwrist.campaign.results.ResultWriter`, and tops the window up. A task is a batch of
consecutive runs (:func:`~softwrist.campaign.runs.execute_runs`): one at first, then as many
as take about :data:`TASK_SECONDS` at the pace of the last finished task (at most
:data:`MAX_BATCH`), so that Dask's own cost of a task (about 10 ms of CPU over the client,
the scheduler and the worker) stays a few per cent of a fast run's; slow runs go one per task.
Each task's key is its first run's id, so the scheduler never holds two copies of a run. When
a worker dies, the scheduler gives its tasks to the other workers (they are redone from the
start, and their rows arrive once). ``resume`` skips the runs whose ids are already written.
A run's row does not depend on its batch.
"""

from __future__ import annotations

import json
import logging
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from itertools import islice
from pathlib import Path
from typing import Any

from distributed import Client, LocalCluster, as_completed
from distributed.security import Security
from tqdm import tqdm

from softwrist.campaign.checks import check_values
from softwrist.campaign.results import ResultWriter, row_schema, scan_parts, set_aside
from softwrist.campaign.runs import execute_runs
from softwrist.campaign.sampling import Run, iter_runs
from softwrist.campaign.spec import CampaignSpec, check_plant
from softwrist.errors import ConfigError

__all__ = [
    "MAX_BATCH",
    "TASK_SECONDS",
    "CampaignOutcome",
    "ClusterError",
    "batch_size",
    "check_campaign",
    "open_client",
    "prepare_folder",
    "run_campaign",
]


#: Wall time of runs [s] a task is given (see the module docstring), and its most runs.
TASK_SECONDS = 0.25
MAX_BATCH = 32


class ClusterError(RuntimeError):
    """The Dask cluster could not be reached or lost runs (a runtime failure, exit status 1)."""


@dataclass(frozen=True)
class CampaignOutcome:
    """What a call of :func:`run_campaign` did.

    Attributes
    ----------
    total : int
        Runs of the spec.
    skipped : int
        Runs already in the folder (``resume``).
    written : int
        Rows written by this call.
    errors, diverged : int
        Of those, runs that raised an error, and runs that diverged.
    lost : int
        Runs the cluster could not finish (rerun with ``resume``).
    elapsed_s : float
        Wall time of the call [s].
    """

    total: int
    skipped: int
    written: int
    errors: int
    diverged: int
    lost: int
    elapsed_s: float


def _check(spec: CampaignSpec, out: Path, resume: bool) -> tuple[set[str], list[tuple[Path, str]]]:
    for study in spec.studies:
        for plant in study.tac.plants if study.tac else (study.plant,):
            check_plant(plant)
    check_values(spec)
    stored = out / "spec.toml"
    if stored.exists():
        if not resume:
            raise ConfigError(f"--out {out} already holds a campaign; add --resume to go on with "
                              "it or choose another folder")  # fmt: skip
        if stored.read_text() != spec.text:
            raise ConfigError(f"--resume: the spec differs from {stored}, the campaign in {out}")
        return scan_parts(out / "runs", row_schema(spec))
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out} is not a folder")
    return set(), []


def check_campaign(spec: CampaignSpec, out: Path, resume: bool) -> list[tuple[Path, str]]:
    """Raise ConfigError if ``spec`` cannot run into ``out`` (a plant that cannot run, a value
    out of range (:func:`~softwrist.campaign.checks.check_values`), a folder holding another
    campaign, or one to resume with a different spec); writes nothing.

    Returns
    -------
    list of (Path, str)
        The part files of the folder that cannot be read (garbage, truncated, other columns),
        each with its one-line error: :func:`prepare_folder` sets them aside and their runs
        are run again.
    """
    return _check(spec, out, resume)[1]


def prepare_folder(spec: CampaignSpec, out: Path, resume: bool) -> set[str]:
    """Check (:func:`check_campaign`) and create the campaign folder, or set aside the parts of
    a resumed folder that cannot be read (renamed ``NAME.corrupt``); returns the ids of the
    runs already written."""
    done, bad = _check(spec, out, resume)
    stored = out / "spec.toml"
    try:
        if stored.exists():
            for part, _ in bad:
                set_aside(part)
            return done
        out.mkdir(parents=True, exist_ok=True)
        meta = {"name": spec.name, "source": spec.source, "runs": spec.n_runs}
        (out / "campaign.json").write_text(json.dumps(meta, indent=1) + "\n")
        tmp = out / ".spec.toml.tmp"
        tmp.write_text(spec.text)
        os.replace(tmp, stored)
    except OSError as exc:
        raise ConfigError(
            f"--out {out}: cannot write the campaign folder: {exc.strerror}"
        ) from None
    return set()


@contextmanager
def open_client(
    scheduler: str | None, workers: int, security: Security | None = None
) -> Iterator[Client]:
    """A client of ``scheduler`` (``tcp://HOST:PORT`` or, with ``security``, ``tls://``; see
    :func:`~softwrist.campaign.cluster.scheduler_security`), or of a new local cluster of
    ``workers`` single-threaded worker processes on 127.0.0.1, closed on exit."""
    if scheduler is None:
        if workers < 1:
            raise ConfigError(f"--workers {workers} must be >= 1")
        try:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address=None,
                                   silence_logs=logging.ERROR)  # fmt: skip
        except OSError as exc:
            raise ClusterError(f"cannot start a local Dask cluster: {exc}") from None
        with cluster, Client(cluster) as client:
            yield client
        return
    try:
        client = Client(scheduler, timeout="10s", security=security)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ClusterError(f"--scheduler {scheduler}: cannot connect: {exc}") from None
    with client:
        yield client


def _bar(spec: CampaignSpec, done: int, progress: bool, warm: bool) -> tqdm:
    """The progress bar: until the first task finishes, what the workers are doing and no ETA
    (the first runs build the designs, and compile them in C: seconds of a single run); then
    the rate and the ETA of the runs since."""
    if warm:
        return tqdm(total=spec.n_runs, initial=done, unit="run", disable=not progress,
                    desc=spec.name, dynamic_ncols=True)  # fmt: skip
    compiled = any(s.plant == "cc-c" or s.backend == "c" for s in spec.studies)
    doing = "compiling the design's C library" if compiled else "starting the first runs"
    return tqdm(total=spec.n_runs, initial=done, disable=not progress, desc=spec.name,
                bar_format=f"{{desc}}: {{n}}/{{total}} runs, {doing} ... [{{elapsed}}]",
                leave=False, dynamic_ncols=True)  # fmt: skip


def _pending(spec: CampaignSpec, done: set[str]) -> Iterator[Run]:
    seen = set(done)
    for run in iter_runs(spec):
        if run.run_id not in seen:
            seen.add(run.run_id)
            yield run


def batch_size(rows: list[dict[str, Any]]) -> int:
    """Runs of the next task: about :data:`TASK_SECONDS` at the mean wall time of ``rows``
    (a finished task's), from 1 to :data:`MAX_BATCH`."""
    mean = sum(float(r["wall_time_s"]) for r in rows) / max(len(rows), 1)
    return max(1, min(MAX_BATCH, int(TASK_SECONDS / max(mean, 1e-6))))


def _window(client: Client) -> int:
    threads = sum(w.get("nthreads", 1) for w in client.scheduler_info()["workers"].values())
    return max(4, 2 * threads)


def run_campaign(
    spec: CampaignSpec,
    out: Path,
    client: Client,
    *,
    resume: bool = False,
    progress: bool = True,
    max_in_flight: int | None = None,
) -> CampaignOutcome:
    """Run every run of ``spec`` not yet in ``out`` on ``client``'s cluster (module docstring).

    Raises
    ------
    ConfigError
        The folder holds another campaign, or a study's plant cannot run.
    """
    t0 = time.perf_counter()
    done = prepare_folder(spec, out, resume)
    writer = ResultWriter(out / "runs", row_schema(spec))
    window = max_in_flight or _window(client)
    runs = _pending(spec, done)
    queue = as_completed()
    counts = {"errors": 0, "diverged": 0, "lost": 0}
    sizes: dict[str, int] = {}  # runs of each task in flight, by key
    batch = 1

    def top_up() -> None:
        while queue.count() < window:
            chunk = list(islice(runs, batch))
            if not chunk:
                return
            key = f"run-{chunk[0].run_id}"
            sizes[key] = len(chunk)
            queue.add(client.submit(execute_runs, chunk, key=key, pure=False))

    bar = _bar(spec, len(done), progress, warm=False)
    warm = False
    try:
        top_up()
        for future in queue:
            n = sizes.pop(future.key)
            try:
                rows = future.result()
            except Exception:  # a task the cluster gave up on (KilledWorker, cancelled)
                counts["lost"] += n
            else:
                for row in rows:
                    writer.add(row)
                    counts["errors"] += row["status"] != "ok"
                    counts["diverged"] += bool(row["diverged"])
                batch = batch_size(rows)
            future.release()
            if not warm:  # the first task's time is the workers' start-up: no ETA from it
                warm = True
                bar.close()
                bar = _bar(spec, bar.n, progress, warm=True)
            bar.update(n)
            top_up()
    finally:
        writer.flush()
        bar.close()
    elapsed = time.perf_counter() - t0
    return CampaignOutcome(spec.n_runs, len(done), writer.written, counts["errors"],
                           counts["diverged"], counts["lost"], elapsed)  # fmt: skip
