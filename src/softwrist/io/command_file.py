"""Recorded live commands: a CSV of ``t, kind, ux, uy``, replayed in time (``docs/live.md``).

One header row ``t,kind,ux,uy``, then one command a row: its time on the loop's clock [s]
(finite, >= 0, not decreasing), its kind (``pose``: ux, uy [rad]; ``velocity``: ux', uy'
[rad/s]) and the two values (finite; a pose within +-pi/2 rad, a rate within +-50 rad/s).
Blank lines and lines starting with ``#`` are skipped. Every problem is one
:class:`~softwrist.errors.ConfigError` naming the file, the line and the field.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable
from pathlib import Path

from softwrist.control.live_command import COMMAND_KINDS, LiveCommand
from softwrist.errors import ConfigError
from softwrist.export.safe_files import write_text_atomic

__all__ = ["COMMAND_COLUMNS", "RATE_MAX", "read_command_file", "write_command_file"]

COMMAND_COLUMNS = ("t", "kind", "ux", "uy")  #: the header row, in this order
RATE_MAX = 50.0  #: largest |ux'|, |uy'| of a velocity command in a file [rad/s]
_POSE_MAX = math.pi / 2


def _number(path: Path, line: int, name: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(f"{path}:{line}: {name} = {text!r} is not a number") from None
    if not math.isfinite(value):
        raise ConfigError(f"{path}:{line}: {name} = {text!r} must be finite")
    return value


def _command(path: Path, line: int, row: list[str], last: float) -> LiveCommand:
    if len(row) != len(COMMAND_COLUMNS):
        raise ConfigError(f"{path}:{line}: {len(row)} fields; a row is t,kind,ux,uy")
    t = _number(path, line, "t", row[0])
    if t < 0 or t < last:
        raise ConfigError(f"{path}:{line}: t = {t:g} s must be >= 0 and not before {last:g} s")
    kind = row[1].strip()
    if kind not in COMMAND_KINDS:
        raise ConfigError(f"{path}:{line}: kind {kind!r} is unknown; allowed: pose, velocity")
    bound, unit = (_POSE_MAX, "rad") if kind == "pose" else (RATE_MAX, "rad/s")
    u = [_number(path, line, name, text) for name, text in zip(("ux", "uy"), row[2:], strict=True)]
    for name, value in zip(("ux", "uy"), u, strict=True):
        if abs(value) > bound:
            raise ConfigError(f"{path}:{line}: {kind} {name} = {value:g} {unit} is beyond "
                              f"+-{bound:g} {unit}")  # fmt: skip
    return LiveCommand(t, kind, (u[0], u[1]))


def read_command_file(path: str | Path) -> list[LiveCommand]:
    """The commands of the file at ``path`` (module docstring), in time order.

    Raises
    ------
    ConfigError
        The file cannot be read, its header is not ``t,kind,ux,uy``, a row is malformed, or it
        holds no command.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise ConfigError(f"{p}: cannot read the command file ({reason})") from None
    rows = [(n, r) for n, r in enumerate(csv.reader(text.splitlines()), start=1)
            if r and not r[0].lstrip().startswith("#")]  # fmt: skip
    if not rows or [c.strip() for c in rows[0][1]] != list(COMMAND_COLUMNS):
        raise ConfigError(f"{p}: the first row must be the header t,kind,ux,uy")
    out: list[LiveCommand] = []
    for line, row in rows[1:]:
        out.append(_command(p, line, [c.strip() for c in row], out[-1].t if out else 0.0))
    if not out:
        raise ConfigError(f"{p}: no command after the header")
    return out


def write_command_file(path: str | Path, commands: Iterable[LiveCommand]) -> None:
    """Write ``commands`` as a command file (module docstring), atomically (``repr`` floats:
    read back exactly)."""
    lines = [",".join(COMMAND_COLUMNS)]
    lines += [f"{c.t!r},{c.kind},{c.u[0]!r},{c.u[1]!r}" for c in commands]
    write_text_atomic(Path(path), "\n".join(lines) + "\n")
