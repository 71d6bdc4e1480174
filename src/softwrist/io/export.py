"""Write a run in one of the exchange formats: the CSV trajectory, MCAP (ROS 2) or MATLAB.

:func:`write_run` is the one entry point; :func:`export_log` converts a log file (a
simulation's ``trajectory.csv`` or a rig's ``LOG.csv``, read with
:func:`~softwrist.io.logs.read_table`). The formats hold the same signals of a
:class:`~softwrist.simulation.results.SimResult`, and a rig log's loop timing:

* ``csv``: ``trajectory.csv`` (:mod:`softwrist.io.logs`);
* ``mcap``: ROS 2 messages for Foxglove and PlotJuggler (:mod:`softwrist.io.mcap_log`; needs the
  ``logs`` extra, ``pip install 'softwrist[logs]'``);
* ``mat``: one MATLAB struct per signal group, with units (:mod:`softwrist.io.mat_log`).
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from pathlib import Path
from types import ModuleType
from typing import Any, Literal, get_args

from softwrist.errors import ConfigError
from softwrist.io.logs import read_table, write_trajectory
from softwrist.io.mat_log import write_mat
from softwrist.io.rig_log import LoopTiming, loop_timing
from softwrist.simulation.results import SimResult

__all__ = ["FORMATS", "Format", "check_format", "export_log", "format_for_path", "write_run"]

Format = Literal["csv", "mcap", "mat"]

#: The formats :func:`write_run` writes, and their file suffixes.
FORMATS: tuple[Format, ...] = get_args(Format)


def format_for_path(path: str | Path) -> Format:
    """The format named by a file's suffix (``run.mcap`` -> ``"mcap"``).

    Raises
    ------
    ConfigError
        If the suffix is none of ``.csv``, ``.mcap``, ``.mat``.
    """
    suffix = Path(path).suffix.lower().lstrip(".")
    for fmt in FORMATS:
        if suffix == fmt:
            return fmt
    raise ConfigError(
        f"{path}: unknown log format {Path(path).suffix or '(no suffix)'!r}; "
        f"allowed: {', '.join('.' + f for f in FORMATS)}"
    )


def _check_target(path: Path) -> None:
    if path.is_dir():
        raise ConfigError(f"{path}: is a directory; give a file name")
    if not path.parent.is_dir():
        raise ConfigError(f"{path}: cannot write: directory {path.parent} does not exist")


def check_format(fmt: str) -> None:
    """Raise ConfigError unless ``fmt`` is a format that can be written here (before a run,
    so that a long run does not end without its file)."""
    if fmt not in FORMATS:
        raise ConfigError(f"log format {fmt!r} is unknown; allowed: {', '.join(FORMATS)}")
    if fmt == "mcap":
        _mcap_module()


def write_run(
    result: SimResult,
    path: str | Path,
    format: Format | None = None,
    *,
    length: float,
    timing: LoopTiming | None = None,
    sidecar: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``result`` to ``path`` in ``format``; returns the path written.

    Parameters
    ----------
    result : SimResult
        The run.
    path : str or Path
        Output file; its directory must exist.
    format : {"csv", "mcap", "mat"}, optional
        The format; by default the one named by the suffix of ``path``.
    length : float
        Backbone length l of the wrist [m] (``WristParams.length``), for the tip pose.
    timing : LoopTiming, optional
        A rig log's loop timing (MCAP ``/rig/timing``, MAT ``timing``; CSV: the log itself).
    sidecar : mapping, optional
        The log's sidecar with the command and the settings of the run (MCAP: the
        ``softwrist_log`` metadata record; MAT: ``meta.sidecar``, JSON text; CSV: merged into
        the new sidecar).

    Raises
    ------
    ConfigError
        Unknown format, unwritable path, or MCAP asked for without the ``logs`` extra.
    """
    out = Path(path)
    fmt = format_for_path(out) if format is None else format
    check_format(fmt)
    if not length > 0:
        raise ConfigError(f"length = {length!r} m must be > 0 (the wrist's backbone length)")
    _check_target(out)
    try:
        if fmt == "csv":
            write_trajectory(result, out, sidecar)
        elif fmt == "mat":
            write_mat(result, out, length, timing, sidecar)
        else:
            _mcap_module().write_mcap(result, out, length, timing=timing, sidecar=sidecar)
    except OSError as exc:
        raise ConfigError(f"{out}: cannot write: {exc.strerror or exc}") from None
    return out


def export_log(path: str | Path, fmt: Format, length: float | None = None) -> Path:
    """Write the log ``path`` (``LOG.csv``) as ``LOG.mcap`` or ``LOG.mat`` beside it.

    The run is the log read with :func:`~softwrist.io.logs.read_log`; a rig log adds its loop
    timing and sidecar. ``length`` [m] defaults to the wrist of the sidecar's settings.
    Returns the file written (the log itself for ``csv``).

    Raises
    ------
    ConfigError
        The log cannot be read, no wrist length is known, or the file cannot be written.
    """
    log = Path(path)
    if fmt == "csv":
        return log
    if log.suffix == f".{fmt}":
        raise ConfigError(f"{log}: the log itself ends in .{fmt}; name it LOG.csv")
    table = read_table(log)
    if length is None:
        wrist = table.meta.get("settings", {}).get("wrist", {})
        length = wrist.get("length") if isinstance(wrist, dict) else None
        if not isinstance(length, float | int):
            raise ConfigError(f"{log}: the sidecar names no wrist length; give one")
    return write_run(table.result(), log.with_suffix(f".{fmt}"), fmt, length=float(length),
                     timing=loop_timing(table), sidecar=table.meta or None)  # fmt: skip


def _mcap_module() -> ModuleType:
    """:mod:`softwrist.io.mcap_log`, imported only when MCAP is written (optional extra)."""
    try:
        return importlib.import_module("softwrist.io.mcap_log")
    except ModuleNotFoundError as exc:
        if not str(exc.name).startswith("mcap"):
            raise
        raise ConfigError(
            "MCAP export needs the 'logs' extra: pip install 'softwrist[logs]'"
        ) from None
