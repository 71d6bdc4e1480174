"""What made a run, for its sidecar: the exact command line, the options as parsed and the
input files by content, so that ``softwrist rerun SIDECAR`` (:mod:`.rerun`) can run it again.

Every sidecar a command writes (``trajectory.json`` of ``simulate``, ``LOG.json`` of ``run``, the
metadata of their ``.mat`` and ``.mcap`` files) holds :func:`invocation` under ``command`` and the
resolved settings under ``settings``. The output rules of those commands live here too: an
existing non-empty output is refused unless ``--overwrite`` (:func:`check_fresh_dir`,
:func:`check_fresh_file`), and a default folder name carries every setting that changes the run
(:func:`settings_hash` for the ones that do not fit in a readable name).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
from pathlib import Path
from typing import Any

from softwrist import __version__
from softwrist.errors import ConfigError
from softwrist.io.logs import jsonable

__all__ = [
    "INPUT_OPTIONS",
    "check_fresh_dir",
    "check_fresh_file",
    "file_sha256",
    "invocation",
    "options",
    "settings_hash",
]

#: The options whose value may name an input file (its content is recorded, by hash).
INPUT_OPTIONS = ("wrist", "controller", "reference_csv", "calib", "base", "marker")
#: Namespace entries that are not settings (the handler, the command line itself).
_NOT_SETTINGS = ("func", "argv")


def file_sha256(path: str | Path) -> str:
    """SHA-256 of a file's bytes, as 64 hex digits."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _inputs(args: argparse.Namespace) -> dict[str, dict[str, str]]:
    """Each input option whose value is an existing file: its path and content hash."""
    out = {}
    for dest in INPUT_OPTIONS:
        value = getattr(args, dest, None)
        if isinstance(value, str | Path) and Path(value).is_file():
            out[dest] = {"path": str(value), "sha256": file_sha256(value)}
    return out


def invocation(args: argparse.Namespace) -> dict[str, Any]:
    """The command that made the run (the ``command`` entry of a sidecar).

    Returns
    -------
    dict
        ``argv`` (the arguments after ``softwrist``, as given; None when the command was not
        started from :func:`softwrist.cli.main.main`), ``cwd`` (the folder the relative paths
        of ``argv`` are relative to), ``softwrist`` (the version) and ``inputs`` (option ->
        ``{"path", "sha256"}`` of every input file, :data:`INPUT_OPTIONS`).
    """
    argv = getattr(args, "argv", None)
    return {
        "argv": None if argv is None else [str(a) for a in argv],
        "cwd": os.getcwd(),
        "softwrist": __version__,
        "inputs": _inputs(args),
    }


def options(args: argparse.Namespace) -> dict[str, Any]:
    """Every option as parsed, defaults included (JSON-ready)."""
    return {k: jsonable(v) for k, v in vars(args).items() if k not in _NOT_SETTINGS}


def settings_hash(settings: object, length: int = 8) -> str:
    """A short hash (``length`` hex digits) of settings, stable across runs and machines."""
    text = json.dumps(jsonable(settings), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:length]


def check_fresh_dir(path: Path, option: str, overwrite: bool) -> None:
    """Raise ConfigError if ``path`` is a folder with files in it and not ``overwrite``."""
    if not overwrite and path.is_dir() and any(path.iterdir()):
        raise ConfigError(
            f"{option} {path}: the folder holds an earlier run's files; "
            "give another folder or add --overwrite"
        )


def check_fresh_file(path: Path, option: str, overwrite: bool) -> None:
    """Raise ConfigError if the file ``path`` exists and not ``overwrite``."""
    if not overwrite and path.exists():
        raise ConfigError(
            f"{option} {path}: the file exists (an earlier run's); "
            "give another name or add --overwrite"
        )
