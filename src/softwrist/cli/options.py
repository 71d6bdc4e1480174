"""Option types, shared option definitions and the checks every subcommand makes up front.

Every numeric option is a :class:`Number`: a finite value in its physical range, so ``nan``,
``inf`` and a value that would cost hours or terabytes are rejected by argparse with a one-line
message naming the option (exit status 2). Output files and folders are checked with
:func:`check_output_file` / :func:`check_output_dir` before any work starts, so a run is never
lost to an output path that cannot be written (and the extras with :mod:`.extras`).

One vocabulary: an option that means the same thing in several commands is defined once here
(:func:`add_wrist_option`, :func:`add_calib_option`, :func:`add_base_option`,
:func:`add_marker_option`, :func:`add_marker_length_option`, :func:`add_plant_set_option`).
A renamed option keeps its old spelling for one release (:func:`deprecated_alias`), which
prints a one-line deprecation warning when used.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from softwrist.errors import ConfigError
from softwrist.io.config import (
    OVERRIDE_ALIASES,
    OVERRIDE_UNITS,
    PRESETS,
    apply_overrides,
    parse_assignments,
)
from softwrist.model.params import WristParams, check_int, check_range

__all__ = [
    "AZIMUTH",
    "SEED",
    "Angle",
    "Number",
    "add_base_option",
    "add_calib_option",
    "add_marker_length_option",
    "add_marker_option",
    "add_plant_set_option",
    "add_renamed",
    "add_wrist_option",
    "check_output_dir",
    "check_output_file",
    "deprecated_alias",
    "deprecated_option",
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


_DEPRECATING: dict[type[argparse.Action], type[argparse.Action]] = {}


def _deprecating(cls: type[argparse.Action]) -> type[argparse.Action]:
    """``cls`` that prints one warning line when called under a deprecated option string."""
    if cls not in _DEPRECATING:

        def __call__(
            self: argparse.Action,
            parser: argparse.ArgumentParser,
            namespace: argparse.Namespace,
            values: Any,
            option_string: str | None = None,
        ) -> None:
            use = getattr(self, "replacement", None)
            if use is not None or option_string in getattr(self, "deprecated_strings", ()):
                print(f"{parser.prog}: warning: {option_string} is deprecated and goes in the "
                      f"next release; use {use or self.option_strings[0]}",
                      file=sys.stderr)  # fmt: skip
            cls.__call__(self, parser, namespace, values, option_string)

        _DEPRECATING[cls] = type(f"Deprecating{cls.__name__}", (cls,), {"__call__": __call__})
    return _DEPRECATING[cls]


def deprecated_alias(action: argparse.Action, *old: str) -> argparse.Action:
    """Mark the option strings ``old`` of ``action`` as deprecated spellings of its first one.

    They still parse to the same value; using one prints ``PROG: warning: OLD is deprecated
    ...; use NEW`` on stderr. ``--help`` shows the new spelling only, with the old ones named
    at the end of its text. Returns ``action``.
    """
    unknown = [s for s in old if s not in action.option_strings[1:]]
    if unknown:
        raise ValueError(f"{unknown} are not alternative spellings of {action.option_strings[0]}")
    if old:
        action.deprecated_strings = old  # type: ignore[attr-defined]
        action.__class__ = _deprecating(type(action))
    return action


def deprecated_option(action: argparse.Action, use: str) -> argparse.Action:
    """Mark the whole option ``action`` deprecated: using it prints ``PROG: warning: OPTION is
    deprecated ...; use USE`` on stderr (``use``: what replaces it). Returns ``action``."""
    action.replacement = use  # type: ignore[attr-defined]
    action.__class__ = _deprecating(type(action))
    return action


def add_renamed(p: Any, name: str, *old: str, **kwargs: Any) -> argparse.Action:
    """``p.add_argument(name, *old, **kwargs)`` with ``old`` its deprecated spellings."""
    return deprecated_alias(p.add_argument(name, *old, **kwargs), *old)


def add_wrist_option(p: Any, role: str = "", old: Sequence[str] = ()) -> argparse.Action:
    """``--wrist WRIST.toml``: the wrist's parameters, a TOML file or a preset name.

    Parameters
    ----------
    p : argparse.ArgumentParser or argument group
        Where the option goes.
    role : str
        What the wrist is in this command, e.g. ``"the controller's model"``.
    old : sequence of str
        Deprecated spellings (:func:`deprecated_alias`).
    """
    what = f" ({role})" if role else ""
    return add_renamed(
        p,
        "--wrist",
        *old,
        dest="wrist",
        metavar="WRIST.toml",
        help=f"wrist parameters{what}: a TOML file or a preset ({', '.join(PRESETS)}); "
        "default: the default wrist (preset default)",
    )


def add_calib_option(
    p: Any, old: Sequence[str] = (), *, required: bool = False, default_help: str | None = None
) -> argparse.Action:
    """``--calib CAM.yaml``: the camera calibration (intrinsics, distortion, image size)."""
    tail = (
        "required"
        if required
        else default_help or "default: the packaged 640x480, f = 615 px example"
    )
    return add_renamed(
        p,
        "--calib",
        *old,
        dest="calib",
        type=Path,
        required=required,
        default=None,
        metavar="CAM.yaml",
        help="camera calibration, OpenCV FileStorage YAML or JSON (camera_matrix [px], "
        f"distortion_coefficients, image_width/height [px], as calibrate camera writes); {tail}",
    )


def add_base_option(p: Any, marker_spec: bool = False) -> argparse.Action:
    """``--base BASE.yaml``: camera_T_base (4x4 [m]), or with ``marker_spec`` a base marker."""
    spec = " or a base-marker spec (base_marker_id, base_marker_length [m], base_T_marker)"
    action: argparse.Action = p.add_argument(
        "--base",
        type=Path,
        default=None,
        metavar="BASE.yaml",
        help="camera-to-base transform camera_T_base (4x4 [m], as calibrate base writes)"
        f"{spec if marker_spec else ''}; default: the packaged side view at 0.3 m",
    )
    return action


def add_marker_option(p: Any) -> argparse.Action:
    """``--marker MARKER.yaml``: the tip marker's dictionary, id, side and pose on the tip."""
    action: argparse.Action = p.add_argument(
        "--marker",
        type=Path,
        default=None,
        metavar="MARKER.yaml",
        help="tip marker config (dictionary, marker_id, marker_length [m], tip_T_marker 4x4 "
        "[m]); default: the packaged DICT_4X4_50 id 0, 25 mm",
    )
    return action


#: A side printed on paper [m], up to 1 m: an ArUco marker's black square, a board's square.
PRINT_LENGTH = Number(float, 0.0, 1.0, low_open=True, unit="m")


def add_marker_length_option(
    p: Any, marker: str, default: str, old: Sequence[str] = (), *, required: bool = False
) -> argparse.Action:
    """``--marker-length M``: the side of ``marker``'s black square [m]; ``default`` says what
    it is when not given."""
    return add_renamed(
        p,
        "--marker-length",
        *old,
        dest="marker_length",
        type=PRINT_LENGTH,
        required=required,
        default=None,
        metavar="M",
        help=f"side of the {marker}'s black square [m], e.g. 0.025; {default}",
    )


def add_plant_set_option(p: Any, text: str) -> argparse.Action:
    """``--plant-set NAME=VALUE`` (repeatable): the simulated wrist's changes, with units."""
    names = ", ".join(f"{n} [{OVERRIDE_UNITS[OVERRIDE_ALIASES[n]]}]" for n in OVERRIDE_ALIASES)
    action: argparse.Action = p.add_argument(
        "--plant-set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help=f"{text} (repeatable; SI units), e.g. kb=0.35 or zeta=0.05; names: {names} "
        "(default: none, the plant is the model)",
    )
    return action
