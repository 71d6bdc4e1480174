"""``softwrist rerun SIDECAR``: run again the command a sidecar records, and check the copy.

A sidecar (``trajectory.json`` of ``softwrist simulate``, ``LOG.json`` of ``softwrist run``)
holds the command line that made its run, the folder it ran in and the hash of every input
file (:mod:`.record`). ``rerun`` checks those files (a changed or missing one is refused: the
rerun could not be the same run), warns when the softwrist version differs, runs the command
again from the recorded folder with its output sent to a new place (``--out``; by default
``DIR-rerun`` for a simulation, ``LOG-rerun.csv`` for a rig log), then compares the new log with
the original: a simulation's ``trajectory.csv`` byte for byte, a rig log column by column but
for the columns of wall-clock time (:func:`~softwrist.io.rig_log.wall_clock_columns`). Exit
status 0 when the copy is identical, 1 when it differs (one line naming the columns), 2 for bad
input (a sidecar without a command line, a changed input file, an output that exists, a run
on the hardware, which cannot be made to do it again). A real-time run of the virtual rig is
rerun with a warning: its timing follows the machine's load; ``--fast`` runs reproduce.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from softwrist import __version__
from softwrist.cli.record import check_fresh_dir, check_fresh_file, file_sha256
from softwrist.errors import ConfigError
from softwrist.io.logs import read_sidecar, read_table, sidecar_path
from softwrist.io.rig_log import wall_clock_columns

__all__ = ["differences", "register", "rerun_argv", "run"]

#: The option that names each rerunnable command's output, and whether it is a folder.
OUTPUTS = {"simulate": ("--out", True), "run": ("--log", False)}


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``rerun`` subcommand."""
    p = sub.add_parser(
        "rerun",
        help="run a recorded simulate or run command again and check it reproduces",
        description=(
            "Runs again the command a run's sidecar records (DIR/trajectory.json of simulate, "
            "LOG.json of run), from the folder it ran in, into a new place, and compares the "
            "new log with the original: a simulation's trajectory.csv byte for byte, a rig "
            "log in every column but the wall-clock ones (jitter_us, compute_us, solve_us, "
            "the board's motor_F<label>_pos and device_flags). An input file (--config, "
            "--controller, --reference-csv, a calibration) that changed since the run is "
            "refused, a different softwrist version warned about. Exit status 0 when the "
            "copy is identical, 1 when it differs (naming the columns), 2 for bad input."
        ),
    )
    p.add_argument(
        "sidecar",
        metavar="SIDECAR",
        help="the run's trajectory.json (simulate) or LOG.json (run), or the CSV beside it",
    )
    p.add_argument(
        "--out",
        metavar="PATH",
        help="where the rerun writes: a folder for simulate (default: the original's with "
        "-rerun), a log for run (default: LOG-rerun.csv beside the original)",
    )
    p.add_argument("--overwrite", action="store_true", help="write over an earlier rerun's output")
    p.set_defaults(func=run)


def _command(side: Path) -> dict[str, Any]:
    """The recorded command of the sidecar ``side``, checked: a simulation, or a run of the
    virtual rig (a run on hardware is refused: its wrist cannot be made to do it again)."""
    if not side.is_file():
        raise ConfigError(f"{side}: no such sidecar (a run's trajectory.json or LOG.json)")
    doc = read_sidecar(side.with_suffix(".csv"))
    command = doc.get("command")
    settings = doc.get("settings")
    if isinstance(settings, dict) and settings.get("virtual") is False:
        raise ConfigError(f"{side}: a run on the hardware cannot be reproduced; rerun runs "
                          "simulations and the virtual rig")  # fmt: skip
    if isinstance(settings, dict) and settings.get("virtual") and not settings.get("fast", True):
        print(
            f"softwrist rerun: warning: {side} is a real-time run: its timing, and so its "
            "log, follows the machine's load; --fast runs reproduce",
            file=sys.stderr,
        )
    argv = command.get("argv") if isinstance(command, dict) else None
    if not isinstance(argv, list) or not argv:
        raise ConfigError(f"{side}: the sidecar holds no command line (written by an older "
                          "softwrist, or not from the command line)")  # fmt: skip
    if argv[0] not in OUTPUTS:
        raise ConfigError(f"{side}: rerun runs simulate and run, not {argv[0]!r}")
    assert isinstance(command, dict)
    return command


def _check_inputs(side: Path, cwd: Path, inputs: dict[str, Any]) -> None:
    """Refuse a rerun whose input files are gone or changed since the run."""
    for dest, rec in inputs.items():
        option = "--" + dest.replace("_", "-")
        if not isinstance(rec, dict) or not {"path", "sha256"} <= set(rec):
            raise ConfigError(f"{side}: the record of {option} is not a path and a SHA-256")
        path = cwd / rec["path"]
        if not path.is_file():
            raise ConfigError(f"{side}: {option} {rec['path']} is gone; the rerun needs it")
        if file_sha256(path) != rec["sha256"]:
            raise ConfigError(
                f"{side}: {option} {rec['path']} changed since the run (its SHA-256 "
                "differs); the rerun would not be the same run"
            )


def rerun_argv(argv: Sequence[str], option: str, target: Path, overwrite: bool) -> list[str]:
    """The recorded ``argv`` with its output sent to ``target`` (argparse keeps the last value
    of an option) and ``--overwrite`` only if asked for again."""
    kept = [a for a in argv if a != "--overwrite"]
    return [*kept, option, str(target), *["--overwrite"] * overwrite]


def differences(original: Path, copy: Path, rig: bool = False) -> list[str]:
    """What differs between two logs: [] when ``copy`` is ``original`` byte for byte (a rig
    log's: in every column but its wall-clock ones), else the names of the columns (or
    ``rows``) that differ."""
    if not rig and original.read_bytes() == copy.read_bytes():
        return []
    a, b = read_table(original), read_table(copy)
    skip = wall_clock_columns(list(a.columns)) if rig else ()
    if len(a.columns["t"]) != len(b.columns["t"]) or a.dropped != b.dropped:
        return ["rows"]
    empty = a.columns["t"][:0]
    out = [
        name
        for name, col in a.columns.items()
        if name not in skip and col.tobytes() != b.columns.get(name, empty).tobytes()
    ]
    out += [name for name in b.columns if name not in a.columns]
    if a.events != b.events:
        out.append("event")
    return out or ([] if rig else ["formatting"])


def run(args: argparse.Namespace) -> int:
    """Rerun the recorded command (module docstring); the exit status."""
    from softwrist.cli.main import main

    given = Path(args.sidecar)
    side = sidecar_path(given) if given.suffix == ".csv" else given
    command = _command(side)
    argv, cwd = [str(a) for a in command["argv"]], Path(str(command.get("cwd", ".")))
    if not cwd.is_dir():
        raise ConfigError(f"{side}: the run's folder {cwd} is gone; the rerun's paths need it")
    _check_inputs(side, cwd, dict(command.get("inputs") or {}))
    option, is_dir = OUTPUTS[argv[0]]
    original = side.with_suffix(".csv")
    if not original.is_file():
        raise ConfigError(f"{side}: the log {original} beside it is gone; nothing to compare")
    if args.out is not None:
        target = Path(args.out).absolute()
    elif is_dir:
        target = original.parent.absolute().with_name(original.parent.name + "-rerun")
    else:
        target = original.absolute().with_name(original.stem + "-rerun.csv")
    check = check_fresh_dir if is_dir else check_fresh_file
    check(target, "--out", args.overwrite)
    new_log = target / original.name if is_dir else target
    if new_log.absolute() == original.absolute():
        raise ConfigError(f"--out {target}: that is the original run's; give another place")
    recorded = command.get("softwrist")
    if recorded != __version__:
        print(f"softwrist rerun: warning: the run was made by softwrist {recorded}, this is "
              f"{__version__}; the copy may differ", file=sys.stderr)  # fmt: skip
    with contextlib.chdir(cwd):
        status = main(rerun_argv(argv, option, target, args.overwrite))
    if status == 2 or not new_log.is_file():
        return status or 1
    diff = differences(original, new_log, rig=not is_dir)
    if diff:
        print(f"softwrist rerun: {new_log} differs from {original} in {', '.join(diff)}",
              file=sys.stderr)  # fmt: skip
        return 1
    how = "byte for byte" if is_dir else "in every column but the wall-clock ones"
    print(f"reproduced: {new_log} is {original} {how}")
    return 0
