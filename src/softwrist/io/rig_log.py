"""The rig loop's per-cycle log (``LOG.csv`` + ``LOG.json``, :mod:`softwrist.io.logs`).

``LOG.csv`` is plain CSV, a header row then one row per cycle (:func:`log_columns`): the columns
every log has (:data:`~softwrist.io.logs.SHARED_COLUMNS` and the tensions ``F<label>`` the
controller commanded, sorted by tendon number), then the rig's own: the camera's ``gamma_meas``
[rad] and ``reproj_px``, the estimate's ``alpha_dot_est`` [rad/s], the plant's tensions
``Ftrue<label>`` [N] (virtual rig; NaN on hardware), each motor's target and position
``motor_F<label>_target``, ``motor_F<label>_pos`` [microsteps] (named by the tendon it pulls,
same order), ``flags`` (``FLAG_*``), ``device_flags``, ``rx_errors``, ``jitter_us``,
``compute_us``, ``solve_us`` [us], ``qp_ok`` and the ``event`` text. ``LOG.json`` holds the
run's settings, the command that made it (``softwrist rerun LOG.json`` runs it again), the
provenance, the tendon labels and units at the start, and the stop (its
reason, whether the device confirmed the motors disabled) once :func:`record_outcome` wrote it.

Rows are CSV written by the :mod:`csv` module (an event text with a comma or a quote is quoted)
with one ``write(2)`` each, so every row reaches the operating system when it is written (a
crash of the program loses nothing), and a thread forces them to disk every ``fsync_s`` of wall
time whether or not rows arrive (a stalled loop leaves nothing unsynced for longer).

A full disk: the writer sets aside ``reserve_bytes`` in a ballast file next to the log when it
opens (its name removed at once, so that no file is left however the program ends); the first
failed write frees it, completes the row, records the error in
:attr:`RigLogWriter.error` and raises, so that the loop can stop and still log its safe stop.

On hardware the true angle is unknown and its columns are NaN; :func:`read_rig_log` (the one
reader, :func:`~softwrist.io.logs.read_log`) then uses the estimate, so a rig log plots and
evaluates (``compute_metrics``) like a simulation.
"""

from __future__ import annotations

import csv
import io
import math
import os
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from softwrist.errors import ConfigError
from softwrist.io.logs import (
    FLAG_OUTER,
    FLAG_STOPPING,
    FLAG_UNREACHABLE,
    FORMAT_VERSION,
    SHARED_COLUMNS,
    LogTable,
    column_units,
    read_log,
    read_sidecar,
    read_table,
    sidecar_path,
    tension_columns,
    write_sidecar,
)
from softwrist.provenance import provenance
from softwrist.simulation.results import SimResult

__all__ = [
    "FLAG_FRAME",
    "FLAG_HOLD",
    "FLAG_OUTER",
    "FLAG_STOPPING",
    "FLAG_UNREACHABLE",
    "FLAG_VALID",
    "LoopTiming",
    "RigLogWriter",
    "log_columns",
    "loop_timing",
    "read_rig_log",
    "read_rig_log_events",
    "record_outcome",
    "wall_clock_columns",
]

FloatArray = NDArray[np.float64]

FLAG_FRAME = 1  #: a camera frame was processed in this cycle
FLAG_VALID = 2  #: ... and it was valid
FLAG_HOLD = 4  #: marker lost: the motors are held in place

_RIG = ("gamma_meas", "reproj_px", "alpha_dot_est")
_TAIL = ("flags", "device_flags", "rx_errors", "jitter_us", "compute_us", "solve_us", "qp_ok")


def wall_clock_columns(columns: Sequence[str]) -> tuple[str, ...]:
    """The columns of a rig log that follow the wall clock rather than the run: the host's
    ``jitter_us``, ``compute_us`` and ``solve_us``, and what the board reports of its steppers
    (``motor_F<label>_pos``, ``device_flags``: it steps them on its own clock, also when the
    loop runs in simulated time), so two runs of one command differ only in these."""
    timing = ("jitter_us", "compute_us", "solve_us", "device_flags")
    return tuple(
        c for c in columns if c in timing or (c.startswith("motor_") and c.endswith("_pos"))
    )


def log_columns(labels: Sequence[int]) -> tuple[str, ...]:
    """Column names of a rig log for tendons numbered ``labels`` (module docstring)."""
    forces = tension_columns(labels)
    motors = tuple(f"motor_{f}_target" for f in forces) + tuple(f"motor_{f}_pos" for f in forces)
    return (*SHARED_COLUMNS, *forces, *_RIG, *tension_columns(labels, "Ftrue"), *motors, *_TAIL,
            "event")  # fmt: skip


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
        Tendon numbers (the column suffixes), in the model's order.
    meta : mapping
        The run's settings for the sidecar (motion, ``gamma`` [rad], ``motion_start`` [s],
        rate_hz, the wrist, the controller ...; dataclasses are written as tables).
    fsync_s : float
        Interval of the forced writes to disk [s] (<= 0: after every row).
    reserve_bytes : int
        Disk space set aside for the rows after a full disk (0: none).
    command : mapping, optional
        The command that made the run (the sidecar's ``command``: its argv, folder and input
        files, :func:`softwrist.cli.record.invocation`).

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
        command: Mapping[str, object] | None = None,
    ) -> None:
        self.path = Path(path)
        if not self.path.parent.is_dir():
            raise ConfigError(f"log directory {self.path.parent} not found")
        if sidecar_path(self.path) == self.path:
            raise ConfigError(f"log {self.path}: a .json name is the sidecar's; name it LOG.csv")
        self.columns = log_columns(labels)
        self.rows = 0
        self.syncs = 0  #: forced writes to disk done
        self.error: str | None = None  #: the first failure to write or sync, one line
        self._partial = False  # a failed write left part of a row in the file
        self._reserve: int | None = None  # the ballast's descriptor (its file has no name)
        self._fd = -1
        try:
            self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_CLOEXEC,
                               0o644)  # fmt: skip
            if reserve_bytes:
                self._reserve = _ballast(self.path, reserve_bytes)
            self._put(self._line(self.columns).encode())
            write_sidecar(self.path, {
                "format": "softwrist log", "version": FORMAT_VERSION, "source": "rig",
                "tendon_labels": sorted(labels), "columns": column_units(self.columns),
                "motion_start_s": float(meta.get("motion_start", 0.0)),  # type: ignore[arg-type]
                "gamma_rad": float(meta.get("gamma", 0.0)),  # type: ignore[arg-type]
                "settings": dict(meta), "command": None if command is None else dict(command),
                "provenance": provenance(), "outcome": None,
            })  # fmt: skip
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
            os.close(reserve)  # its file has no name: closing it frees the space
        except OSError:
            return False
        return True


def _ballast(log: Path, size: int) -> int:
    """An open descriptor of ``size`` zero bytes on the log's file system, in a file whose name
    is removed at once: the space is held while the writer runs and freed when the descriptor
    closes, however the process ends (a SIGKILL leaves no LOG.csv.reserve behind)."""
    name = log.with_name(log.name + ".reserve")
    fd = os.open(name, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_CLOEXEC, 0o600)
    try:
        name.unlink()
        data = memoryview(bytes(size))
        while data:
            data = data[os.write(fd, data) :]
    except BaseException:
        os.close(fd)
        name.unlink(missing_ok=True)
        raise
    return fd


def record_outcome(path: str | Path, outcome: Mapping[str, Any]) -> str:
    """Add how the run ended (stop reason, ``motors_disabled_confirmed``, ...) to the sidecar
    of the log ``path``; "" or, if it could not be written, why (one line, for the report)."""
    side = sidecar_path(path)
    try:
        doc = read_sidecar(path)
        write_sidecar(path, {**doc, "outcome": dict(outcome)})
    except (OSError, ConfigError) as exc:
        return f"; sidecar {side} not updated: {_one_line(exc)}"
    return ""


def read_rig_log(path: str | Path, *, include_stop: bool = False) -> SimResult:
    """A rig log as a :class:`SimResult`: :func:`~softwrist.io.logs.read_log`."""
    return read_log(path, include_stop=include_stop)


def read_rig_log_events(path: str | Path) -> list[tuple[float, int, str]]:
    """The rows of a rig log that carry an event: (t [s], flags, event text)."""
    table = read_table(path)
    if table.events is None or "flags" not in table.columns:
        raise ConfigError(f"{path}: not a rig log (no flags and event columns)")
    t, flags = table.columns["t"], table.columns["flags"]
    return [(float(t[i]), int(flags[i]), e) for i, e in enumerate(table.events) if e]


@dataclass(frozen=True, eq=False)
class LoopTiming:
    """The rig loop's timing per cycle (shapes (N,)), for the exchange formats.

    Attributes
    ----------
    t : ndarray
        Scheduled cycle time [s].
    jitter_s, compute_s : ndarray
        Start of the cycle after its schedule, and its compute time [s].
    solve_s : ndarray
        QP solve time of the outer step in the cycle [s] (NaN if none ran).
    flags : ndarray of int
        The cycle's ``FLAG_*``.
    """

    t: FloatArray
    jitter_s: FloatArray
    compute_s: FloatArray
    solve_s: FloatArray
    flags: NDArray[np.int64]


def loop_timing(table: LogTable) -> LoopTiming | None:
    """The timing columns of a rig log read with :func:`~softwrist.io.logs.read_table` (all
    its rows, the safe stop's too), or None for a log without them (a simulation's)."""
    c = table.columns
    if not {"jitter_us", "compute_us", "solve_us", "flags"} <= c.keys():
        return None
    return LoopTiming(c["t"], c["jitter_us"] * 1e-6, c["compute_us"] * 1e-6,
                      c["solve_us"] * 1e-6, c["flags"].astype(np.int64))  # fmt: skip
