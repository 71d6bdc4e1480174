"""The rig loop's per-cycle CSV log, and a reader that returns a SimResult.

A log starts with one ``#`` line of metadata (``key=value`` pairs separated by ``;``), then a
header and one row per cycle (:data:`COLUMNS`; angles in rad, tensions in N, motor positions in
microsteps, times in s or us as named). Rows are CSV written by the :mod:`csv` module (an event
text with a comma or a quote is quoted) with one ``write(2)`` each, so every row reaches the
operating system when it is written (a crash of the program loses nothing), and a thread forces
them to disk every ``fsync_s`` of wall time whether or not rows arrive (a stalled loop leaves
nothing unsynced for longer).

A full disk: the writer sets aside ``reserve_bytes`` in a ballast file next to the log when it
opens; the first failed write frees it, completes the row, records the error in
:attr:`RigLogWriter.error` and raises, so that the loop can stop and still log its safe stop.

On hardware the true angle is unknown and its columns are NaN; :func:`read_rig_log` then uses
the estimate, so a rig log plots and evaluates (``compute_metrics``) like a simulation.
"""

from __future__ import annotations

import csv
import io
import math
import os
import threading
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from softwrist.errors import ConfigError
from softwrist.simulation.results import SimResult

__all__ = [
    "FLAG_FRAME",
    "FLAG_HOLD",
    "FLAG_OUTER",
    "FLAG_STOPPING",
    "FLAG_UNREACHABLE",
    "FLAG_VALID",
    "RigLogWriter",
    "log_columns",
    "read_rig_log",
    "read_rig_log_events",
    "read_rig_log_meta",
]

FloatArray = NDArray[np.float64]

FLAG_FRAME = 1  #: a camera frame was processed in this cycle
FLAG_VALID = 2  #: ... and it was valid
FLAG_HOLD = 4  #: marker lost: the motors are held in place
FLAG_OUTER = 8  #: the outer (MPC) step ran in this cycle
FLAG_STOPPING = 16  #: the safe stop's ramp to pretension
FLAG_UNREACHABLE = 32  #: the allocation could not reach the demanded force

_HEAD = ("t", "alpha_ref", "alpha_dot_ref", "alpha", "alpha_dot", "ux", "uy")
_MID = ("alpha_meas", "gamma_meas", "reproj_px", "alpha_est", "alpha_dot_est", "v")
_TAIL = ("flags", "device_flags", "rx_errors", "jitter_us", "compute_us", "solve_us", "qp_ok")


def log_columns(labels: Sequence[int]) -> tuple[str, ...]:
    """Column names for tendons numbered ``labels`` (commanded F, plant Ftrue, 4 motors)."""
    forces = tuple(f"F{k}" for k in labels) + tuple(f"Ftrue{k}" for k in labels)
    motors = tuple(f"target{i}" for i in range(1, 5)) + tuple(f"pos{i}" for i in range(1, 5))
    return (*_HEAD, *_MID, *forces, *motors, *_TAIL, "event")


def _fmt(x: object) -> str:
    if isinstance(x, str):
        return x
    if isinstance(x, bool | int | np.integer):
        return str(int(x))
    v = float(x)  # type: ignore[arg-type]
    return "nan" if math.isnan(v) else f"{v:.9g}"


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:300] or type(exc).__name__


class RigLogWriter:
    """Write a rig log (module docstring); :meth:`close` it (it owns a sync thread).

    Parameters
    ----------
    path : str or Path
        The CSV file (created or replaced).
    labels : sequence of int
        Tendon numbers (the column suffixes).
    meta : mapping
        Metadata for the first line (motion, gamma [rad], motion_start [s], rate_hz, ...).
    fsync_s : float
        Interval of the forced writes to disk [s] (<= 0: after every row).
    reserve_bytes : int
        Disk space set aside for the rows after a full disk (0: none).

    Raises
    ------
    ConfigError
        The directory is missing, or the log and its reserve cannot be written.
    """

    def __init__(
        self,
        path: str | Path,
        labels: Sequence[int],
        meta: Mapping[str, object],
        fsync_s: float = 0.1,
        reserve_bytes: int = 32768,
    ) -> None:
        self.path = Path(path)
        if not self.path.parent.is_dir():
            raise ConfigError(f"log directory {self.path.parent} not found")
        self.columns = log_columns(labels)
        self.rows = 0
        self.syncs = 0  #: forced writes to disk done
        self.error: str | None = None  #: the first failure to write or sync, one line
        self._partial = False  # a failed write left part of a row in the file
        self._reserve = self.path.with_name(self.path.name + ".reserve") if reserve_bytes else None
        info = {**meta, "tendon_labels": ",".join(str(k) for k in labels)}
        head = "# softwrist rig log v1; " + "; ".join(f"{k}={v}" for k, v in info.items())
        self._fd = -1
        try:
            self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_CLOEXEC,
                               0o644)  # fmt: skip
            if self._reserve is not None:
                self._reserve.write_bytes(bytes(reserve_bytes))
            self._put((head + "\n" + self._line(self.columns)).encode())
        except OSError as exc:
            self._close_fd()
            self._drop_reserve()
            raise ConfigError(f"cannot write the log {self.path}: {_one_line(exc)}") from None
        self._fsync_s = float(fsync_s)
        self._stop = threading.Event()
        self._syncer: threading.Thread | None = None
        if self._fsync_s > 0:
            self._syncer = threading.Thread(target=self._sync_loop, name="softwrist-log-sync",
                                            daemon=True)  # fmt: skip
            self._syncer.start()

    @staticmethod
    def _line(values: Sequence[object]) -> str:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow([_fmt(v) for v in values])
        return buf.getvalue()

    def _put(self, data: bytes) -> None:  # all of it, or OSError (self._partial says if some)
        view = memoryview(data)
        while view:
            try:
                n = os.write(self._fd, view)
            except OSError:
                self._partial = self._partial or len(view) < len(data)
                raise
            view = view[n:]

    def write(self, values: Sequence[object]) -> None:
        """Write one row, values in the order of :attr:`columns`.

        Raises
        ------
        ValueError
            The number of values is not the number of columns.
        OSError
            The row could not be written (a full disk: the reserve is freed and the row
            completed if it fits; the error stays in :attr:`error`).
        """
        if self._fd < 0:
            return
        if len(values) != len(self.columns):
            raise ValueError(f"a log row needs {len(self.columns)} values, got {len(values)}")
        data = self._line(values).encode()
        try:
            if self._partial:  # end the row a failed write cut short (the reader skips it)
                self._put(b"\n")
                self._partial = False
            self._put(data)
        except OSError as exc:
            if self.error is None:
                self.error = f"log write failed: {_one_line(exc)}"
            if self._drop_reserve():
                try:
                    self._put(b"\n" + data if self._partial else data)
                    self._partial = False
                    self.rows += 1
                except OSError:
                    pass
            raise
        self.rows += 1
        if self._fsync_s <= 0:
            self.flush()

    def _sync_loop(self) -> None:
        while not self._stop.wait(self._fsync_s):
            self.flush()

    def flush(self) -> None:
        """Force the rows written so far to disk (a failure is recorded in :attr:`error`)."""
        fd = self._fd
        if fd < 0:
            return
        try:
            os.fsync(fd)
            self.syncs += 1
        except OSError as exc:
            if self.error is None:
                self.error = f"log sync failed: {_one_line(exc)}"

    def close(self) -> None:
        """Stop the sync thread, sync and close, free the reserve (idempotent; never raises)."""
        if self._syncer is not None:
            self._stop.set()
            self._syncer.join()
            self._syncer = None
        self.flush()
        self._close_fd()
        self._drop_reserve()

    def _close_fd(self) -> None:
        fd, self._fd = self._fd, -1
        if fd >= 0:
            try:
                os.close(fd)
            except OSError as exc:
                if self.error is None:
                    self.error = f"log close failed: {_one_line(exc)}"

    def _drop_reserve(self) -> bool:
        reserve, self._reserve = self._reserve, None
        if reserve is None:
            return False
        try:
            reserve.unlink()
        except OSError:
            return False
        return True


def read_rig_log_meta(path: str | Path) -> dict[str, str]:
    """The metadata line of a rig log as a dict of strings."""
    with Path(path).open() as fh:
        first = fh.readline()
    if not first.startswith("# softwrist rig log"):
        raise ConfigError(f"{path}: not a softwrist rig log (no metadata line)")
    items = [p.split("=", 1) for p in first[1:].split(";") if "=" in p]
    return {k.strip(): v.strip() for k, v in items}


def _rows(path: Path) -> tuple[list[str], list[list[str]]]:
    """Header and complete rows; the event of a row written unquoted (older logs) is rejoined."""
    with path.open(newline="") as fh:
        rows = list(csv.reader(line for line in fh if not line.startswith("#")))
    if not rows:
        raise ConfigError(f"{path}: empty rig log")
    header, body = rows[0], []
    n = len(header)
    for r in rows[1:]:
        if len(r) > n:
            r = [*r[: n - 1], ",".join(r[n - 1 :])]
        if len(r) == n and _numeric(r[:-1]):
            body.append(r)
    return header, body


def _numeric(fields: list[str]) -> bool:
    try:
        for f in fields:
            float(f)
    except ValueError:
        return False
    return True


def _table(path: Path) -> tuple[dict[str, FloatArray], list[str]]:
    header, body = _rows(path)
    if not body:
        raise ConfigError(f"{path}: rig log has no complete rows")
    cols = {name: np.array([float(r[i]) for r in body]) for i, name in enumerate(header[:-1])}
    return cols, [r[-1] for r in body]


def read_rig_log_events(path: str | Path) -> list[tuple[float, int, str]]:
    """The rows of a rig log that carry an event: (t [s], flags, event text)."""
    header, body = _rows(Path(path))
    i_t, i_flags = header.index("t"), header.index("flags")
    return [(float(r[i_t]), int(float(r[i_flags])), r[-1]) for r in body if r[-1]]


def read_rig_log(path: str | Path, *, include_stop: bool = False) -> SimResult:
    """Read a rig log into a :class:`SimResult` (incomplete trailing rows are skipped).

    Where the true angle is NaN (hardware) the estimate stands in for it; tensions are the
    plant's where known, else the commanded ones. The safe stop's ramp rows are left out
    unless ``include_stop``.
    """
    p = Path(path)
    meta = read_rig_log_meta(p)
    labels = tuple(int(k) for k in meta.get("tendon_labels", "").split(",") if k)
    c, _ = _table(p)
    keep = include_stop | ((c["flags"].astype(np.int64) & FLAG_STOPPING) == 0)
    if not np.any(keep):
        raise ConfigError(f"{p}: rig log has no rows before the safe stop")
    c = {k: v[keep] for k, v in c.items()}

    def known(a: str, b: str) -> FloatArray:
        return np.where(np.isfinite(c[a]), c[a], c[b])

    cmd = np.column_stack([c[f"F{k}"] for k in labels])
    true = np.column_stack([c[f"Ftrue{k}"] for k in labels])
    outer = (c["flags"].astype(np.int64) & FLAG_OUTER) != 0
    gamma = float(meta.get("gamma", "0"))
    alpha = known("alpha", "alpha_est")
    return SimResult(
        t=c["t"], alpha=alpha, alpha_dot=known("alpha_dot", "alpha_dot_est"),
        gamma=np.where(np.isfinite(c["ux"]), np.arctan2(c["uy"], c["ux"]), gamma),
        ux=np.where(np.isfinite(c["ux"]), c["ux"], c["alpha_est"] * math.cos(gamma)),
        uy=np.where(np.isfinite(c["uy"]), c["uy"], c["alpha_est"] * math.sin(gamma)),
        alpha_ref=c["alpha_ref"], alpha_dot_ref=c["alpha_dot_ref"],
        alpha_meas=c["alpha_meas"], alpha_est=c["alpha_est"], v=c["v"],
        tensions=np.where(np.isfinite(true), true, cmd), tendon_labels=labels,
        tip_force=np.zeros_like(c["t"]), step_t=c["t"][outer],
        step_solve_time_s=c["solve_us"][outer] * 1e-6,
        step_slack=np.zeros(int(outer.sum())),
        step_iterations=np.zeros(int(outer.sum()), dtype=np.int64),
        step_ok=c["qp_ok"][outer] != 0,
        unreachable=int(np.count_nonzero(c["flags"].astype(np.int64) & FLAG_UNREACHABLE)),
        motion_start=float(meta.get("motion_start", "0")),
    )  # fmt: skip
