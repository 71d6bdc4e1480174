"""Campaign results on disk: Parquet part files of finished runs, written as runs finish.

Layout of a campaign folder::

    DIR/spec.toml          the spec as run (``--resume`` requires the same text)
    DIR/campaign.json      its name, source (shipped name or absolute path) and run count
    DIR/runs/part-TTTTTTTTTTTTTTTTTTTT-XXXXXXXX.parquet   (T: write time [ns], X: random)

A part file holds the rows of the runs that finished since the previous one; it is written to a
hidden temporary name and renamed (atomic on POSIX), so a killed campaign leaves only whole
files and loses only the runs that had not been written. A part that cannot be read (not
Parquet, or not this campaign's columns: :func:`read_part`) is set aside by ``--resume`` as
``part-....parquet.corrupt`` (kept, no longer read) and its runs are run again. Every part has
the same schema (from the spec), one row per run, one column per field of
:func:`~softwrist.campaign.runs.execute_run` (a spec with a TAC study: also
:data:`~softwrist.campaign.tac_spec.TAC_COLUMNS`).
"""

from __future__ import annotations

import math
import os
import time
import uuid
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from softwrist.campaign.runs import METRIC_COLUMNS
from softwrist.campaign.spec import BOOL_PARAMETERS, CampaignSpec
from softwrist.campaign.tac_spec import TAC_COLUMNS
from softwrist.errors import ConfigError

__all__ = [
    "CORRUPT_SUFFIX",
    "TIMED_COLUMNS",
    "ResultWriter",
    "read_part",
    "read_results",
    "row_schema",
    "scan_parts",
    "set_aside",
]

_INT_METRICS = ("solver_failures", "qp_iterations_max", "unreachable_points")
#: Columns whose values are measured clocks (not reproducible bit for bit).
TIMED_COLUMNS = ("wall_time_s", "cpu_time_s", "solve_time_median_us", "solve_time_p99_us")
#: Columns every row has a value in.
_REQUIRED = ("run_id", "index", "study", "design", "motion", "status")
#: Appended to the name of a part that cannot be read when ``--resume`` sets it aside.
CORRUPT_SUFFIX = ".corrupt"


def row_schema(spec: CampaignSpec) -> pa.Schema:
    """The Parquet schema of the rows of ``spec`` (with the TAC columns if a study is TAC)."""
    return _schema(spec.parameters, any(s.tac is not None for s in spec.studies))


def _schema(parameters: tuple[str, ...], tac: bool = False) -> pa.Schema:
    cols: list[tuple[str, pa.DataType]] = [
        ("run_id", pa.string()), ("index", pa.int64()), ("study", pa.string()),
        ("design", pa.string()), ("motion", pa.string()), ("plant", pa.string()),
        ("backend", pa.string()), ("preset", pa.string()), ("sample", pa.int64()),
        ("camera_seed", pa.int64()),
    ]  # fmt: skip
    for p in parameters:
        cols.append((f"param_{p}", pa.bool_() if p in BOOL_PARAMETERS else pa.float64()))
    for m in METRIC_COLUMNS:
        kind = pa.bool_() if m == "diverged" else pa.int64() if m in _INT_METRICS else None
        cols.append((m, kind or pa.float64()))
    if tac:
        kinds = {"trial": pa.int64(), "tac_completed": pa.bool_()}
        cols += [(c, kinds.get(c, pa.float64())) for c in TAC_COLUMNS]
    cols += [("status", pa.string()), ("error", pa.string()), ("duration_s", pa.float64()),
             ("wall_time_s", pa.float64()), ("cpu_time_s", pa.float64()),
             ("versions", pa.string())]  # fmt: skip
    return pa.schema(cols)


class ResultWriter:
    """Collects finished rows and writes them as part files.

    Parameters
    ----------
    folder : Path
        ``DIR/runs``.
    schema : pyarrow.Schema
        From :func:`row_schema`.
    max_rows : int
        A part is written when this many rows are waiting ...
    max_wait_s : float
        ... or when a row arrives this long [s] after the previous part was written. Slow runs
        are so written one by one as they finish; fast runs in parts of up to ``max_rows``
        rows, at most about one per ``max_wait_s``. A SIGKILL of the client loses the rows
        still waiting (at most ``max_wait_s`` of finished runs) and the runs in flight.
    """

    def __init__(self, folder: Path, schema: pa.Schema, max_rows: int = 256,
                 max_wait_s: float = 1.0) -> None:  # fmt: skip
        self.folder = folder
        self.schema = schema
        self.max_rows = max_rows
        self.max_wait_s = max_wait_s
        self.rows: list[dict[str, Any]] = []
        self.written = 0
        self._last = -math.inf
        folder.mkdir(parents=True, exist_ok=True)

    def add(self, row: dict[str, Any]) -> None:
        """Queue a row; write a part if enough rows wait or the last part is old enough."""
        self.rows.append(row)
        if len(self.rows) >= self.max_rows or time.monotonic() - self._last >= self.max_wait_s:
            self.flush()

    def flush(self) -> None:
        """Write the waiting rows as one part file (nothing if none wait)."""
        if not self.rows:
            return
        names = self.schema.names
        table = pa.Table.from_pylist([{k: r.get(k) for k in names} for r in self.rows],
                                     schema=self.schema)  # fmt: skip
        stem = f"part-{time.time_ns():020d}-{uuid.uuid4().hex[:8]}"
        tmp = self.folder / f".{stem}.tmp"
        pq.write_table(table, tmp)
        os.replace(tmp, self.folder / f"{stem}.parquet")
        self.written += len(self.rows)
        self.rows = []
        self._last = time.monotonic()


def _parts(folder: Path) -> list[Path]:
    return sorted(folder.glob("part-*.parquet")) if folder.is_dir() else []


def _check_columns(table: pa.Table, schema: pa.Schema | None) -> str | None:
    """What is wrong with the columns of a part (None: nothing): against ``schema`` exactly,
    or (None) against the columns every campaign has, with ``param_*`` of bool or double."""
    want = schema if schema is not None else _schema(())
    have = table.schema
    for f in want:
        if f.name not in have.names:
            return f"it has no column {f.name!r}"
        if not have.field(f.name).type.equals(f.type):
            return f"its column {f.name!r} is {have.field(f.name).type}, not {f.type}"
    for f in have:
        if f.name in want.names:
            continue
        if schema is not None:
            return f"its column {f.name!r} is not one of this spec's"
        if f.name.startswith("param_") and f.type not in (pa.bool_(), pa.float64()):
            return f"its column {f.name!r} is {f.type}, not bool or double"
    for name in _REQUIRED:
        if table.column(name).null_count:
            return f"its column {name!r} has rows without a value"
    return None


def read_part(path: Path, schema: pa.Schema | None = None) -> pa.Table:
    """The rows of one part file.

    Parameters
    ----------
    path : Path
        A ``part-*.parquet`` file.
    schema : pyarrow.Schema, optional
        The columns it must have exactly (:func:`row_schema`); None: those every campaign has.

    Raises
    ------
    ConfigError
        Naming the file, if it is not a Parquet file (garbage, truncated) or its columns are not
        a campaign's.
    """
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        msg = " ".join(str(exc).split())[:200]
        raise ConfigError(f"{path}: not a readable Parquet part ({msg})") from None
    problem = _check_columns(table, schema)
    if problem is not None:
        raise ConfigError(f"{path}: not a part of this campaign: {problem}")
    return table


def read_results(folder: Path) -> pa.Table:
    """Every row of a campaign's ``runs`` folder, each run once (its first row), in run order.

    Raises
    ------
    ConfigError
        No part files or no rows, or a part that cannot be read (:func:`read_part`).
    """
    parts = _parts(folder)
    if not parts:
        raise ConfigError(f"{folder}: no results (no part-*.parquet files)")
    tables = [read_part(p) for p in parts]
    if not any(t.num_rows for t in tables):
        raise ConfigError(f"{folder}: no results ({len(parts)} part files without rows)")
    try:
        table = pa.concat_tables(tables, promote_options="default")
    except pa.ArrowException as exc:
        raise ConfigError(f"{folder}: the part files do not fit together: {exc}") from None
    ids = table.column("run_id").to_pylist()
    first: dict[str, int] = {}
    for i, rid in enumerate(ids):
        first.setdefault(rid, i)
    order = table.column("index").to_numpy()
    keep = sorted(first.values(), key=lambda i: int(order[i]))
    return table.take(keep)


def scan_parts(folder: Path, schema: pa.Schema) -> tuple[set[str], list[tuple[Path, str]]]:
    """The run ids written in ``folder`` and the parts that cannot be read, each with its
    one-line error (:func:`read_part` against ``schema``)."""
    ids: set[str] = set()
    bad: list[tuple[Path, str]] = []
    for p in _parts(folder):
        try:
            ids.update(str(x) for x in read_part(p, schema).column("run_id").to_pylist())
        except ConfigError as exc:
            bad.append((p, str(exc)))
    return ids, bad


def set_aside(part: Path) -> Path:
    """Rename an unreadable part to ``NAME.corrupt`` (kept, no longer read); returns the new
    path."""
    new = part.with_name(part.name + CORRUPT_SUFFIX)
    os.replace(part, new)
    return new
