"""``softwrist twin``: the MuJoCo twin of a wrist; ``twin export`` writes its MJCF.

The twin options (:func:`add_twin_options`, :func:`twin_settings`) are shared with
``softwrist simulate --plant twin``: a preset (``--twin``) and ``--twin-set NAME=VALUE``
changes of its imperfections, each checked (one line naming the option, exit status 2).
"""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from softwrist.cli.options import add_wrist_option, check_output_file
from softwrist.errors import ConfigError
from softwrist.io.config import load_wrist, parse_assignments, parse_bool
from softwrist.simulation.mjcf import TWIN_PRESETS, TwinSettings, twin_preset
from softwrist.simulation.study import with_payload

__all__ = ["TWIN_SETTINGS", "add_twin_options", "register", "run", "twin_settings"]

#: The names ``--twin-set`` accepts (the fields of TwinSettings).
TWIN_SETTINGS = tuple(f.name for f in dataclasses.fields(TwinSettings))


def add_twin_options(p: argparse.ArgumentParser) -> None:
    """Add ``--twin PRESET`` and ``--twin-set NAME=VALUE`` to ``p``."""
    p.add_argument(
        "--twin",
        choices=TWIN_PRESETS,
        default="default",
        help="the twin's imperfections: ideal (none), default (friction 0.1, 5 %% spring "
        "spread, torsion, slack, disc contact), paper-rig (the paper's rig: springs 0.9 x, "
        "damping 0.1, 10 %% spread) (default: default)",
    )
    p.add_argument(
        "--twin-set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help=f"change one twin setting (repeatable; SI units, as in docs/twin.md); names: "
        f"{', '.join(TWIN_SETTINGS)} (default: none, the preset's)",
    )


def _value(name: str, raw: str, field: dataclasses.Field[Any]) -> object:
    word = raw.strip().lower()
    if name in ("torsion_ratio", "damping_ratio") and word == "none":
        return None
    if field.type in ("bool", bool):
        return parse_bool(f"--twin-set {name}", raw)
    if field.type in ("str", str):
        return raw.strip()
    try:
        number = float(raw)
    except ValueError:
        raise ConfigError(f"--twin-set {name}={raw!r}: the value is not a number") from None
    if field.type in ("int", int):
        if not number.is_integer() or not 0 <= number < 2**32:
            raise ConfigError(f"--twin-set {name}={raw!r}: the value must be an integer 0..2^32-1")
        return int(number)
    return number


def twin_settings(preset: str, items: Sequence[str]) -> TwinSettings:
    """The preset's settings with the ``--twin-set NAME=VALUE`` items applied.

    Raises
    ------
    ConfigError
        Naming ``--twin-set`` and the item: malformed, an unknown name, a value of the wrong
        kind or out of its range.
    """
    base = twin_preset(preset)
    fields = {f.name: f for f in dataclasses.fields(TwinSettings)}
    changes: dict[str, object] = {}
    for name, raw in parse_assignments(items, "--twin-set").items():
        if name not in fields:
            raise ConfigError(
                f"--twin-set {name}: unknown setting; allowed: {', '.join(TWIN_SETTINGS)}"
            )
        changes[name] = _value(name, raw, fields[name])
    try:
        return dataclasses.replace(base, **changes)  # type: ignore[arg-type]
    except ConfigError as exc:
        raise ConfigError(f"--twin-set: {exc}") from None


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``twin`` subcommand and its ``export`` action."""
    p = sub.add_parser(
        "twin",
        help="the MuJoCo twin of the wrist (export its MJCF)",
        description="The MuJoCo twin: a chain of rigid discs built from the wrist's parameters.",
    )
    actions = p.add_subparsers(dest="twin_action", metavar="ACTION", required=True)
    e = actions.add_parser(
        "export",
        help="write the twin's MJCF (open it in MuJoCo's viewer)",
        description=(
            "Writes the twin of the wrist as an MJCF document: `python -m mujoco.viewer "
            "--mjcf wrist.xml` opens it; the actuators pull_<label> pull the tendons."
        ),
    )
    e.add_argument("--out", required=True, metavar="FILE.xml", help="MJCF file to write")
    add_wrist_option(e)
    e.add_argument(
        "--payload", action="store_true", help="add the 0.4 kg hand at the tip (default: none)"
    )
    add_twin_options(e)
    e.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write the MJCF; 0 (bad input raises ConfigError: exit 2)."""
    from softwrist.io.twin_export import export_mjcf

    out = Path(args.out)
    check_output_file(out, "--out")
    settings = twin_settings(args.twin, args.twin_set)
    wrist = with_payload(load_wrist(args.wrist), args.payload)
    export_mjcf(wrist, out, settings)
    print(f"wrote {out} (MuJoCo: python -m mujoco.viewer --mjcf {out})")
    return 0
