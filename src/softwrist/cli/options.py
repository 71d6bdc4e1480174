"""Option types and output checks shared by the subcommands.

Every numeric option is a :class:`Number`: a finite value in its physical range, so ``nan``,
``inf`` and a value that would cost hours or terabytes are rejected by argparse with a one-line
message naming the option (exit status 2). Output files and folders are checked with
:func:`check_output_file` / :func:`check_output_dir` before any work starts, so a run is never
lost to an output path that cannot be written.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import tempfile
from collections.abc import Sequence
from pathlib import Path

from softwrist.errors import ConfigError
from softwrist.io.config import apply_overrides, parse_assignments
from softwrist.model.params import WristParams, check_int, check_range

__all__ = [
    "AZIMUTH",
    "SEED",
    "Angle",
    "Number",
    "check_output_dir",
    "check_output_file",
    "plant_wrist",
]


class Number:
    """An argparse ``type``: a finite int or float in ``[low, high]`` (open ends if asked).

    Parameters
    ----------
    kind : {float, int}
        The type of the value (an int range must have finite integer ends).
    low, high : float
        The allowed range, in the option's unit.
    low_open, high_open : bool
        Exclude the end points.
    unit : str
        Unit for the message, e.g. ``"s"``.
    """

    def __init__(
        self,
        kind: type[int] | type[float],
        low: float = -math.inf,
        high: float = math.inf,
        *,
        low_open: bool = False,
        high_open: bool = False,
        unit: str = "",
    ) -> None:
        self.kind = kind
        self.low, self.high = low, high
        self.low_open, self.high_open = low_open, high_open
        self.unit = unit
        self.__name__ = "integer" if kind is int else "number"  # argparse's "invalid <name>"

    def __call__(self, text: str) -> int | float:
        try:
            value: int | float = self.kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {self._a()}") from None
        try:
            if isinstance(value, int):
                check_int("value", value, int(self.low), int(self.high), unit=self.unit)
            else:
                check_range("value", value, self.low, self.high, low_open=self.low_open,
                            high_open=self.high_open, unit=self.unit)  # fmt: skip
        except ConfigError as exc:
            raise argparse.ArgumentTypeError(str(exc).removeprefix("value = ")) from None
        return value

    def _a(self) -> str:
        return "an integer" if self.kind is int else "a number"

    def __repr__(self) -> str:
        return f"Number({self.kind.__name__}, {self.low:g}, {self.high:g})"


class Angle(Number):
    """An argparse ``type`` for an angle, the one convention of every command: a number with
    its unit, ``35deg`` (or ``35°``) or ``0.61rad``; a bare number is in radians (SI, as every
    unit-less number of the command line). Returned in radians, range-checked in radians.

    Parameters
    ----------
    low, high : float
        The allowed range [rad].
    low_open, high_open : bool
        Exclude the end points.
    """

    _FORM = re.compile(r"^\s*(.+?)\s*(deg|°|rad)?\s*$")

    def __init__(
        self,
        low: float = -math.inf,
        high: float = math.inf,
        *,
        low_open: bool = False,
        high_open: bool = False,
    ) -> None:
        super().__init__(float, low, high, low_open=low_open, high_open=high_open, unit="rad")
        self.__name__ = "angle"

    def __call__(self, text: str) -> float:
        m = self._FORM.match(text)
        try:
            value = float(m.group(1)) if m is not None else math.nan
        except ValueError:
            m = None
        if m is None:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not an angle (a number with its unit: 35deg or 0.61rad)"
            )
        if m.group(2) in ("deg", "°"):
            value = math.radians(value)
        try:
            check_range("value", value, self.low, self.high, low_open=self.low_open,
                        high_open=self.high_open, unit="rad")  # fmt: skip
        except ConfigError as exc:
            hint = (
                ""
                if m.group(2)
                else f" (a bare number is radians: write {m.group(1)}deg for degrees)"
            )
            raise argparse.ArgumentTypeError(str(exc).removeprefix("value = ") + hint) from None
        return value

    def __repr__(self) -> str:
        return f"Angle({self.low:g}, {self.high:g})"


#: A bending-plane azimuth: one turn either way.
AZIMUTH = Angle(-2 * math.pi, 2 * math.pi)
#: A random seed: numpy's SeedSequence and OpenCV take 0 .. 2^32 - 1 everywhere.
SEED = Number(int, 0, 2**32 - 1)


def _probe(folder: Path, option: str, path: Path) -> None:
    """Create and remove a file in ``folder``: the only check that /proc, a read-only mount or
    a full quota cannot fool."""
    try:
        fd, name = tempfile.mkstemp(prefix=".softwrist-probe-", dir=folder)
    except OSError as exc:
        where = "" if folder == path else f" in {folder}"
        raise ConfigError(f"{option} {path}: cannot write{where}: {exc.strerror}") from None
    os.close(fd)
    os.unlink(name)


def check_output_file(path: Path, option: str) -> None:
    """Raise ConfigError unless ``path`` can be created or overwritten as a regular file.

    Nothing is left behind: the folder is probed with a temporary file that is removed.
    """
    if path.is_dir():
        raise ConfigError(f"{option} {path} is a directory; give a file name")
    if path.exists() and not path.is_file():
        raise ConfigError(f"{option} {path} is not a regular file")
    parent = path.parent
    if not parent.is_dir():
        what = "is not a directory" if parent.exists() else "does not exist"
        raise ConfigError(f"{option} {path}: the folder {parent} {what}")
    if path.exists() and not os.access(path, os.W_OK):
        raise ConfigError(f"{option} {path}: the file is not writable")
    _probe(parent, option, path)


def check_output_dir(path: Path, option: str) -> None:
    """Raise ConfigError unless ``path`` is, or can be created as, a writable folder.

    The folder is not created here: the caller creates it when the work starts.
    """
    existing = path
    while not existing.exists():
        if existing.parent == existing:
            break
        existing = existing.parent
    if not existing.is_dir():
        where = "" if existing == path else f" ({existing} is a file)"
        raise ConfigError(f"{option} {path} is not a folder{where}")
    _probe(existing, option, path)


def plant_wrist(
    model: WristParams, items: Sequence[str], file_overrides: Sequence[tuple[str, str]] = ()
) -> WristParams:
    """The simulated wrist: ``model`` with a controller file's ``[plant]`` overrides, then the
    ``--plant-set NAME=VALUE`` items (the one parser of both ``simulate`` and ``run``).

    Raises
    ------
    ConfigError
        Naming ``--plant-set`` and the item, for a malformed item, an unknown name or a value
        out of range.
    """
    cli = parse_assignments(items, "--plant-set")
    try:
        apply_overrides(model, cli)
    except ConfigError as exc:
        raise ConfigError(f"--plant-set {exc}") from None
    return apply_overrides(model, dict(file_overrides) | cli)
