"""Generated bad input for every subcommand: a one-line error, exit status 2, nothing written.

The cases are generated, not listed: every numeric option found by walking the subcommands'
argparse parsers at 0, -1, nan, inf, -inf and 1e308; every field of every shipped preset and
controller file mutated (wrong type, string for number or bool, number for bool, NaN, inf,
negative, huge, missing, unknown key); the calibration, base and marker YAML files; the log CSV
formats of ``identify``; output paths that cannot be written; ``--plant-set``, ``--occlude``,
seeds and controller factories. Each case is run in-process through
:func:`softwrist.cli.main.main` and must end with exit status 2, one line on stderr naming what
is wrong, no traceback and no file left behind. The few values that are valid (``--gamma 0``,
``damping_ratio = 0`` ...) are listed explicitly in :data:`VALID_NUMBERS` and
:data:`VALID_FIELDS` from the physics of the option, and must succeed (or fail cleanly).

``python tests/cli/test_bad_input.py [--fork]`` runs every case (``--fork``: each in a child
process with a time and memory cap) and prints the counts tried / clean per class.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import math
import os
import shutil
import signal
import sys
import tomllib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import tomli_w

import softwrist
from softwrist.cli import main as cli_main

PRESETS = Path(softwrist.__file__).parent / "presets"
WRIST_PRESETS = ("default", "config-b", "paper-3-tendon", "paper-printed")

CLASSES = (
    "output paths",
    "type coercion",
    "unbounded cost",
    "silently ignored",
    "identify",
    "track",
    "controller factory",
)


@dataclass(frozen=True)
class Case:
    """One command line and the files it needs.

    ``argv`` and file contents may hold ``{tmp}`` (the case's own folder) and ``{assets}`` (the
    shared valid inputs). ``expect`` is "reject" (exit 2, one line naming ``names``), "ok" (exit
    0), "accept" (run it: exit 0, or a clean one-line failure) or "parse" (valid but expensive:
    it must get through argument parsing; it is not run).
    """

    cls: str
    id: str
    argv: tuple[str, ...]
    files: tuple[tuple[str, str | bytes], ...] = ()
    expect: str = "reject"
    names: str = ""
    dirs: tuple[str, ...] = ()


# ------------------------------------------------------------------------- numeric options

#: The required arguments of each subcommand, pointing at valid, cheap inputs.
BASE_ARGV: dict[str, tuple[str, ...]] = {
    "model": ("model", "--alpha", "0.3"),
    "simulate": ("simulate", "--out", "{tmp}/sim", "--no-plots"),
    "reproduce": ("reproduce", "--out", "{tmp}/rep", "--no-plots"),
    "identify": ("identify", "--log", "{assets}/log.csv", "--out", "{tmp}/fit.toml"),
    "track": ("track", "--source", "{assets}/frames", "--out", "{tmp}/poses.csv"),
    "render": ("render", "--alpha", "0.3", "--gamma", "0", "--out", "{tmp}/r.png"),
    "run": ("run", "--virtual", "--fast", "--log", "{tmp}/run.csv"),
    "export": ("export", "--design", "paper", "--out", "{tmp}/exp"),
    "campaign": ("campaign", "mismatch", "--out", "{tmp}/camp", "--no-progress"),
    "tac": ("tac", "--trials", "1", "--workers", "1", "--out", "{tmp}/tac", "--no-plots"),
    "calibrate board": (
        "calibrate",
        "board",
        "--board",
        "9x6",
        "--square",
        "0.02",
        "--out",
        "{tmp}/board.png",
    ),
    "calibrate camera": (
        "calibrate",
        "camera",
        "--images",
        "{assets}/frames",
        "--board",
        "9x6",
        "--square",
        "0.02",
        "--out",
        "{tmp}/camera.yaml",
    ),
    "calibrate base": (
        "calibrate",
        "base",
        "--images",
        "{assets}/frames",
        "--calib",
        "{assets}/camera.yaml",
        "--marker-id",
        "0",
        "--marker-length",
        "0.02",
        "--out",
        "{tmp}/base.yaml",
    ),
}
#: Commands whose accepted cases would run a simulation, a rig loop, an export (it fetches
#: DAQP's sources) or a campaign: parsed, not run.
EXPENSIVE = ("simulate", "reproduce", "run", "export", "campaign", "calibrate camera",
             "calibrate base", "tac")  # fmt: skip
SWEEP = ("0", "-1", "nan", "inf", "-inf", "1e308")

#: (command, option) -> the sweep values that are physically valid for it.
VALID_NUMBERS: dict[tuple[str, str], set[str]] = {
    ("model", "--alpha"): {"0", "-1"},  # |alpha| <= pi/2, signed in its plane
    ("model", "--gamma"): {"0", "-1"},  # any azimuth
    ("export", "--gamma"): {"0", "-1"},
    ("simulate", "--gamma-deg"): {"0", "-1"},
    ("simulate", "--gamma"): {"0", "-1"},
    ("simulate", "--seed"): {"0"},
    ("simulate", "--payload-mass"): {"0"},  # holding nothing
    ("render", "--alpha"): {"0"},  # alpha >= 0: the azimuth gives the direction
    ("render", "--gamma"): {"0", "-1"},
    ("render", "--blur"): {"0"},
    ("render", "--noise"): {"0"},
    ("render", "--seed"): {"0"},
    ("render", "--marker-id"): {"0"},
    ("track", "--marker-id"): {"0"},
    ("calibrate base", "--marker-id"): {"0"},
    ("run", "--seed"): {"0"},
    ("run", "--target"): {"0", "-1"},  # signed in the bending plane (rad)
    ("run", "--start"): {"0"},
    ("run", "--pretension"): {"0"},  # slack tendons are allowed, negative tension is not
    ("tac", "--seed"): {"0"},
    ("tac", "--dwell"): {"0"},  # reaching the target completes the trial
}


def _numeric(action: argparse.Action) -> bool:
    kind = getattr(action.type, "kind", action.type)
    return kind in (int, float)


def subcommand_parsers() -> Iterator[tuple[str, argparse.ArgumentParser]]:
    """("command [subcommand ...]", parser) of every subcommand at every depth."""
    return cli_main.subcommand_parsers(cli_main.build_parser())


def _spelling(action: argparse.Action) -> str:
    """The option's current long spelling (its deprecated ones print a warning line)."""
    old = getattr(action, "deprecated_strings", ())
    return [s for s in action.option_strings if s not in old][-1]


def numeric_options() -> Iterator[tuple[str, str]]:
    """(command, option) of every numeric option of every subcommand, from the parsers."""
    for name, p in subcommand_parsers():
        for action in p._actions:
            if action.option_strings and _numeric(action):
                yield name, _spelling(action)


def _strip(argv: tuple[str, ...], option: str) -> tuple[str, ...]:
    out, skip = [], False
    for a in argv:
        if skip:
            skip = False
        elif a == option:
            skip = True
        else:
            out.append(a)
    return tuple(out)


def numeric_cases() -> Iterator[Case]:
    for command, option in numeric_options():
        base = _strip(BASE_ARGV[command], option)
        for value in SWEEP:
            valid = value in VALID_NUMBERS.get((command, option), set())
            expect = "reject"
            if valid:
                expect = "parse" if command in EXPENSIVE else "accept"
            cls = "unbounded cost" if value == "1e308" else "silently ignored"
            yield Case(
                cls,
                f"{command} {option} {value}",
                (*base, f"{option}={value}"),
                expect=expect,
                names=option,
            )


# --------------------------------------------------------------------- file-field mutations

#: Fields for which 0 or -1 is a valid value (from the physics of the field).
VALID_FIELDS: dict[str, set[str]] = {
    "wrist.disc_mass_kg": {"0"},  # point masses on the backbone alone
    "wrist.disc_inertia_x_kg_m2": {"0"},
    "wrist.disc_inertia_z_kg_m2": {"0"},
    "wrist.backbone_mass_kg": {"0"},
    "wrist.damping_ratio": {"0"},
    "tendons.mass_kg": {"0"},
    "tendons.tension_min_N": {"0"},
    "payload.com_offset_m": {"0", "-1"},  # a hand may sit behind the tip, within 1 m
    "payload.inertia_x_kg_m2": {"0"},
    "payload.inertia_z_kg_m2": {"0"},
    "payload.mass_kg": {"0"},
    "mpc.weight_alpha": {"0"},
    "mpc.weight_alpha_dot": {"0"},
    "mpc.weight_dv": {"0"},
    "mpc.weight_v": {"0"},
    "mpc.ecr_alpha": {"0"},
    "inner.pretension_N": {"0"},
    "reference.target_deg": {"0", "-1"},
}
#: Fields that may be left out (the dataclass default applies).
OPTIONAL = True


def _dump(doc: dict[str, Any]) -> str:
    return tomli_w.dumps(doc)


def _mutations(value: Any) -> Iterator[tuple[str, str, Any]]:
    """(class, label, new value) of the mutations of one field's valid value."""
    if isinstance(value, bool):
        yield "type coercion", "string for bool", "false"
        yield "type coercion", "number for bool", 0
        yield "type coercion", "string yes", "yes"
    elif isinstance(value, int | float):
        yield "type coercion", "string for number", str(value)
        yield "type coercion", "bool for number", True
        yield "type coercion", "list for number", [value]
        yield "silently ignored", "nan", math.nan
        yield "silently ignored", "inf", math.inf
        yield "silently ignored", "-1", -1
        yield "silently ignored", "0", 0
        yield "unbounded cost", "huge", 1e12 if isinstance(value, float) else 10**12
    elif isinstance(value, str):
        yield "type coercion", "number for string", 1
        yield "type coercion", "bool for string", True
    elif isinstance(value, list):
        yield "type coercion", "string for list", "1, 2"
        yield "type coercion", "number for list", 1
        yield "type coercion", "string element", [str(v) for v in value]
        yield "type coercion", "bool element", [True for _ in value]
        yield "silently ignored", "nan element", [math.nan for _ in value]
        yield "silently ignored", "empty list", []
        yield "unbounded cost", "100000 elements", [value[0]] * 100_000


def _field_cases(
    kind: str, name: str, doc: dict[str, Any], argv: Callable[[str], tuple[str, ...]]
) -> Iterator[Case]:
    """Mutations of each field of a TOML document ``doc`` (tables of one level)."""
    for table, body in doc.items():
        if not isinstance(body, dict):
            continue
        for key, value in body.items():
            full = f"{table}.{key}"
            for cls, label, new in _mutations(value):
                mutated = {t: dict(b) if isinstance(b, dict) else b for t, b in doc.items()}
                mutated[table][key] = new
                valid = label in VALID_FIELDS.get(full, set())
                if (full, label) in (("payload.mass_kg", "0"),):
                    valid = True
                yield Case(
                    cls,
                    f"{kind} {name} {full} {label}",
                    argv("{tmp}/f.toml"),
                    (("f.toml", _dump(mutated)),),
                    "accept" if valid else "reject",
                    key,
                )
            missing = {t: dict(b) if isinstance(b, dict) else b for t, b in doc.items()}
            del missing[table][key]
            yield Case(
                "type coercion",
                f"{kind} {name} {full} missing",
                argv("{tmp}/f.toml"),
                (("f.toml", _dump(missing)),),
                "accept",
            )
        unknown = {t: dict(b) if isinstance(b, dict) else b for t, b in doc.items()}
        unknown[table]["colour"] = "red"
        yield Case(
            "type coercion",
            f"{kind} {name} [{table}] unknown key",
            argv("{tmp}/f.toml"),
            (("f.toml", _dump(unknown)),),
            "reject",
            "colour",
        )


def _wrist_argv(path: str) -> tuple[str, ...]:
    return ("model", "--alpha", "0.3", "--wrist", path)


def _controller_argv(path: str) -> tuple[str, ...]:
    # simulate: every controller field must be rejected before the simulation starts
    return ("simulate", "--controller", path, "--out", "{tmp}/sim", "--no-plots")


def wrist_cases() -> Iterator[Case]:
    for preset in WRIST_PRESETS:
        doc = tomllib.loads((PRESETS / f"{preset}.toml").read_text())
        doc["payload"]["enabled"] = True  # so that the payload's fields are read
        yield from _field_cases("wrist", preset, doc, _wrist_argv)
        for top in ("name", "variant"):
            bad = dict(doc, **{top: 3})
            yield Case(
                "type coercion",
                f"wrist {preset} {top} number",
                _wrist_argv("{tmp}/f.toml"),
                (("f.toml", _dump(bad)),),
                names=top,
            )
    doc = tomllib.loads((PRESETS / "default.toml").read_text())
    dup = {**doc, "tendons": {**doc["tendons"], "labels": [1, 1, 1, 1]}}
    yield Case(
        "silently ignored",
        "wrist duplicate tendon labels",
        _wrist_argv("{tmp}/f.toml"),
        (("f.toml", _dump(dup)),),
        names="labels",
    )
    short = {**doc, "tendons": {**doc["tendons"], "labels": [1, 2]}}
    yield Case(
        "silently ignored",
        "wrist 2 labels for 4 tendons",
        _wrist_argv("{tmp}/f.toml"),
        (("f.toml", _dump(short)),),
        names="labels",
    )
    order = {**doc, "wrist": {**doc["wrist"], "disc_positions_m": [0.03, 0.015]}}
    yield Case(
        "silently ignored",
        "wrist discs out of order",
        _wrist_argv("{tmp}/f.toml"),
        (("f.toml", _dump(order)),),
        names="disc_positions",
    )
    yield Case(
        "type coercion",
        "wrist invalid TOML",
        _wrist_argv("{tmp}/f.toml"),
        (("f.toml", "[wrist\nlength_m = 0.07\n"),),
        names="TOML",
    )
    yield Case(
        "type coercion",
        "wrist binary file",
        _wrist_argv("{tmp}/f.toml"),
        (("f.toml", b"\x00\xff\xfe" * 50),),
        names="f.toml",
    )


def controller_cases() -> Iterator[Case]:
    doc = tomllib.loads((PRESETS / "controller-paper.toml").read_text())
    for case in _field_cases("controller", "paper", doc, _controller_argv):
        yield case if case.expect == "reject" else Case(**{**case.__dict__, "expect": "parse"})
    cost = {
        "p 1000000": ("mpc", "p", 1_000_000),
        "Ts_s 1e-9": ("mpc", "Ts_s", 1e-9),
        "max_iter 1e12": ("mpc", "max_iter", 10**12),
        "m blocks 10^6": ("mpc", "m", [1] * 1_000_000),
        "move_time_s 1e9": ("reference", "move_time_s", 1e9),
    }
    for label, (table, key, value) in cost.items():
        bad = {t: dict(b) for t, b in doc.items()}
        bad[table][key] = value
        yield Case(
            "unbounded cost",
            f"controller {label}",
            _controller_argv("{tmp}/f.toml"),
            (("f.toml", _dump(bad)),),
            names=key,
        )
    for label, value in (("gravity_on maybe", "maybe"), ("kb string", "0.4"), ("kb nan", math.nan)):
        key = label.split()[0]
        bad = {**doc, "plant": {key: value}}
        yield Case(
            "silently ignored",
            f"controller [plant] {label}",
            _controller_argv("{tmp}/f.toml"),
            (("f.toml", _dump(bad)),),
            names=key,
        )
    yield Case(
        "type coercion",
        "controller unknown table",
        _controller_argv("{tmp}/f.toml"),
        (("f.toml", _dump({**doc, "mpcc": {}})),),
        names="mpcc",
    )


# --------------------------------------------------------------------------- YAML files

_CALIB = """%YAML:1.0
---
image_width: {w}
image_height: {h}
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ {fx}, 0.0, 319.5, 0.0, 615.0, 239.5, 0.0, 0.0, 1.0 ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: {nd}
   dt: d
   data: [ {dist} ]
"""


def _calib(**kw: Any) -> str:
    v = {"w": 640, "h": 480, "fx": "615.0", "nd": 5, "dist": "0.0, 0.0, 0.0, 0.0, 0.0"} | kw
    return _CALIB.format(**v)


def _matrix_yaml(key: str, data: str, rows: int = 4, extra: str = "") -> str:
    return (
        f"%YAML:1.0\n---\n{extra}{key}: !!opencv-matrix\n   rows: {rows}\n   cols: 4\n"
        f"   dt: d\n   data: [ {data} ]\n"
    )


def yaml_cases() -> Iterator[Case]:
    render = ("render", "--alpha", "0.3", "--gamma", "0", "--out", "{tmp}/r.png")
    calib = {
        "image_width 10000000": ("unbounded cost", _calib(w=10_000_000)),
        "image_height 100000": ("unbounded cost", _calib(h=100_000)),
        "image_width 0": ("silently ignored", _calib(w=0)),
        "image_width -1": ("silently ignored", _calib(w=-1)),
        "image_width 640.5": ("type coercion", _calib(w=640.5)),
        "image_width string": ("type coercion", _calib(w='"640"')),
        "image_width nan": ("silently ignored", _calib(w=".nan")),
        "fx nan": ("silently ignored", _calib(fx=".nan")),
        "fx -615": ("silently ignored", _calib(fx="-615.0")),
        "fx 1e308": ("unbounded cost", _calib(fx="1e308")),
        "distortion 3 values": ("type coercion", _calib(nd=3, dist="0.0, 0.0, 0.0")),
        "distortion nan": ("silently ignored", _calib(dist="0.0, 0.0, 0.0, 0.0, .nan")),
        "missing camera_matrix": ("type coercion", "%YAML:1.0\n---\nimage_width: 640\n"),
        "not YAML": ("type coercion", "\x00\x01 binary"),
    }
    for label, (cls, text) in calib.items():
        name = "image_" if "image" in label else label.split()[0].replace("fx", "camera_matrix")
        yield Case(
            cls,
            f"calibration {label}",
            (*render, "--calib", "{tmp}/cam.yaml"),
            (("cam.yaml", text),),
            names=name if cls != "type coercion" else "cam.yaml",
        )
    eye = "1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0.3, 0, 0, 0, 1"
    base = {
        "not orthonormal": "2, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0.3, 0, 0, 0, 1",
        "nan": eye.replace("0.3", ".nan"),
        "translation 1e308": eye.replace("0.3", "1e308"),
        "mirror": eye.replace("1, 0, 0, 0, 0, 1", "-1, 0, 0, 0, 0, 1", 1),
    }
    for label, data in base.items():
        cls = "unbounded cost" if "1e308" in label else "silently ignored"
        yield Case(
            cls,
            f"base {label}",
            (*render, "--base", "{tmp}/base.yaml"),
            (("base.yaml", _matrix_yaml("camera_T_base", data)),),
            names="camera_T_base",
        )
    marker_head = 'dictionary: "DICT_4X4_50"\nmarker_id: {id}\nmarker_length: {len}\n'
    marker = {
        "marker_id -1": ("silently ignored", {"id": -1, "len": 0.025}, "marker id"),
        "marker_id 1.5": ("type coercion", {"id": 1.5, "len": 0.025}, "marker id"),
        "marker_id 1000": ("silently ignored", {"id": 1000, "len": 0.025}, "marker id"),
        "marker_length 0": ("silently ignored", {"id": 0, "len": 0}, "marker length"),
        "marker_length nan": ("silently ignored", {"id": 0, "len": ".nan"}, "marker length"),
        "marker_length 1e308": ("unbounded cost", {"id": 0, "len": 1e308}, "marker length"),
    }
    for label, (cls, v, name) in marker.items():
        text = _matrix_yaml(
            "tip_T_marker", eye.replace("0.3", "0.03"), extra=marker_head.format(**v)
        )
        yield Case(
            cls,
            f"marker {label}",
            (*render, "--marker", "{tmp}/marker.yaml"),
            (("marker.yaml", text),),
            names=name,
        )


# ------------------------------------------------------------------------- output paths


def output_cases() -> Iterator[Case]:
    file_outputs = {
        "identify": (BASE_ARGV["identify"], "--out"),
        "track": (BASE_ARGV["track"], "--out"),
        "render": (BASE_ARGV["render"], "--out"),
        "run": (BASE_ARGV["run"], "--log"),
    }
    bad_files = {
        "a directory": ("{tmp}/adir", ("adir",)),
        "under a file": ("{tmp}/afile/x.out", ()),
        "missing folder": ("{tmp}/nowhere/x.out", ()),
        "/dev/full": ("/dev/full", ()),
        "/proc": ("/proc/softwrist-x.out", ()),
    }
    for command, (argv, option) in file_outputs.items():
        base = _strip(argv, option)
        for label, (path, dirs) in bad_files.items():
            yield Case(
                "output paths",
                f"{command} {option} {label}",
                (*base, option, path),
                (("afile", "x"),),
                names=option,
                dirs=dirs,
            )
    for command in ("simulate", "reproduce"):
        base = _strip(BASE_ARGV[command], "--out")
        for label, path in (
            ("a file", "{tmp}/afile"),
            ("under a file", "{tmp}/afile/sub"),
            ("/proc", "/proc/softwrist-x"),
            ("/dev/full", "/dev/full"),
        ):
            yield Case(
                "output paths",
                f"{command} --out {label}",
                (*base, "--out", path),
                (("afile", "x"),),
                names="--out",
            )
        yield Case(
            "output paths",
            f"{command} --out missing folder",
            (*base, "--out", "{tmp}/new/sub"),
            expect="parse",
        )


# ------------------------------------------------------------------- the other classes


def _log_text(rows: int = 400, alpha: Callable[[float], float] | None = None) -> str:
    """A trajectory.csv of the default wrist's four tendons (F1 F2 F4 F5) in quasi-static
    balance: the ulnar pair (F4, F5 at 315 and 45 deg) pulls r cos(45 deg) (F4 + F5 - F1 - F2)
    = kb alpha with kb = 0.5 N m/rad, r = 15 mm (the wrist's inertia is 1e-3 of that)."""
    alpha = alpha or (lambda t: 0.3 + 0.2 * math.sin(2 * math.pi * 1.3 * t))
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(["t", "alpha", "gamma", "F1", "F2", "F4", "F5"])
    for k in range(rows):
        t = k * 0.005
        a = alpha(t)
        f = 1.0 + 0.5 * KB * a / (0.015 * math.cos(math.pi / 4))
        w.writerow([f"{t:.6g}", f"{a:.9g}", "0", "1", "1", f"{f:.9g}", f"{f:.9g}"])
    return out.getvalue()


def _cut_row(text: str, k: int) -> str:
    """``text`` with row ``k`` (0: the header) missing its last value."""
    lines = text.splitlines()
    lines[k] = lines[k].rsplit(",", 1)[0]
    return "\n".join(lines) + "\n"


#: Stiffness of the default wrist [N m/rad], which :func:`_log_text` logs.
KB = 0.5


def identify_cases() -> Iterator[Case]:
    argv = ("identify", "--log", "{tmp}/log.csv", "--out", "{tmp}/fit.toml")
    good = _log_text()
    cut = good[: good.rstrip("\n").rfind(",")]  # the last row cut by a crash
    logs: dict[str, tuple[str | bytes, str, str]] = {
        "binary": (bytes(range(256)) * 20, "reject", "log.csv"),
        "latin-1": (b"t,alpha,gamma,F1,F2,F4,F5\n" + b"\xe9\xe8,1\n" * 30, "reject", "log.csv"),
        "never moves": (_log_text(alpha=lambda t: 0.0), "reject", "move"),
        "constant angle": (_log_text(alpha=lambda t: 0.2), "reject", "move"),
        "last row cut": (cut, "reject", "truncated"),
        "a row missing a column": (_cut_row(good, 100), "reject", "truncated"),
        "empty": ("", "reject", "log.csv"),
        "header only": ("t,alpha,gamma,F1,F2,F4,F5\n", "reject", "log.csv"),
        "missing F5": (good.replace(",F5", ",G5"), "reject", "F5"),
        "nan value": (good.replace("\n0.5,", "\nnan,", 1), "reject", "log.csv"),
        "10 rows": (_log_text(rows=10), "reject", "rows"),
        "text value": (good.replace("\n0.5,", "\nabc,", 1), "reject", "log.csv"),
        "time backwards": (good.replace("\n0.5,", "\n0.1,", 1), "reject", "time"),
    }
    for label, (text, expect, names) in logs.items():
        yield Case("identify", f"identify log {label}", argv, (("log.csv", text),), expect, names)
    yield Case(
        "identify",
        "identify softwrist run log",
        ("identify", "--log", "{assets}/run.csv", "--out", "{tmp}/fit.toml"),
        expect="ok",
    )
    for window in ("1e9", "100", "0.0001"):
        yield Case(
            "unbounded cost" if window != "0.0001" else "silently ignored",
            f"identify --window {window}",
            (*argv, "--window", window),
            (("log.csv", good),),
            names="--window",
        )
    yield Case(
        "output paths",
        "identify fails before the fit",
        (*_strip(argv, "--out"), "--out", "{tmp}/afile/fit.toml"),
        (("log.csv", good), ("afile", "x")),
        names="--out",
    )


def track_cases() -> Iterator[Case]:
    argv = ("track", "--source", "{tmp}/frames", "--out", "{tmp}/poses.csv")
    yield Case(
        "track",
        "track one unreadable image",
        argv,
        (("frames/a.png", "@frame"), ("frames/b.png", b"not a png"), ("frames/c.png", "@frame")),
        expect="ok",
    )
    yield Case(
        "track", "track only unreadable images", argv, (("frames/a.png", b"junk"),),
        names="no readable image",
    )  # fmt: skip
    yield Case(
        "track", "track folder without images", argv, (("frames/x.txt", "x"),), names="frames"
    )
    for value in ("nan", "-1", "0", "inf"):
        yield Case(
            "track",
            f"track --max-reproj {value}",
            (*BASE_ARGV["track"], f"--max-reproj={value}"),
            names="--max-reproj",
        )
    yield Case(
        "track",
        "track a video file that is not a video",
        ("track", "--source", "{tmp}/v.mp4", "--out", "{tmp}/poses.csv"),
        (("v.mp4", b"\x00" * 100),),
        names="v.mp4",
    )


def misc_cases() -> Iterator[Case]:
    run = BASE_ARGV["run"]
    sim = BASE_ARGV["simulate"]
    for command, argv in (("run", run), ("simulate", sim)):
        for item, names in (
            ("kb", "kb"),
            ("kb=", "kb"),
            ("=0.4", "plant-set"),
            ("gravity_on=maybe", "gravity_on"),
            ("kb=nan", "kb"),
            ("kb=-1", "stiffness"),
            ("kb=1e308", "stiffness"),
            ("colour=red", "colour"),
            ("zeta=abc", "zeta"),
        ):
            cls = "unbounded cost" if "1e308" in item else "silently ignored"
            yield Case(
                cls, f"{command} --plant-set {item}", (*argv, f"--plant-set={item}"), names=names
            )
        for item in ("gravity_on=true", "kb=0.4", "gravity_on=false"):
            yield Case(
                "silently ignored",
                f"{command} --plant-set {item} (valid)",
                (*argv, f"--plant-set={item}"),
                expect="parse",
            )
        for seed in ("-1", "4294967296", "1.5"):
            yield Case(
                "silently ignored",
                f"{command} --seed {seed}",
                (*argv, f"--seed={seed}"),
                names="--seed",
            )
    yield Case(
        "silently ignored",
        "render --seed 4294967296",
        (*BASE_ARGV["render"], "--seed=4294967296"),
        names="--seed",
    )
    yield Case(
        "silently ignored",
        "run --plant-set on hardware",
        ("run", "--port", "{tmp}/tty", "--log", "{tmp}/run.csv", "--plant-set", "kb=0.4"),
        names="--plant-set",
    )
    for spec in ("nan:1", "1:nan", "2:1", "-1:1", "1", "a:b", "0:inf", "1:2:3"):
        yield Case(
            "silently ignored",
            f"run --occlude {spec}",
            (*run, f"--occlude={spec}"),
            names="--occlude",
        )
    yield Case(
        "silently ignored", "run --occlude 1:2 (valid)", (*run, "--occlude=1:2"), expect="parse"
    )
    for ts in ("nan", "1e-9", "100"):
        cls = "silently ignored" if ts == "nan" else "unbounded cost"
        yield Case(cls, f"run --ts {ts}", (*run, "--design", "paper", f"--ts={ts}"), names="--ts")
    for spec, names in (
        ("math:sqrt", "math:sqrt"),
        ("builtins:len", "builtins:len"),
        ("math:pi", "math:pi"),
        ("nope.nothing:f", "nope.nothing"),
        ("math:", "math:"),
        (":f", ":f"),
        ("os:getcwd", "os:getcwd"),
        ("softwrist.errors:ConfigError", "ConfigError"),
        ("../../etc:passwd", "../../etc:passwd"),  # a path, not a module: no relative import
        ("os.path:", "os.path:"),
        ("a b:c", "a b:c"),
        ("{tmp}/exits:make", "exits:make"),
    ):
        yield Case(
            "controller factory",
            f"run --design {spec}",
            (*run, "--duration", "0.2", "--design", spec),
            names=names,
        )
    yield Case(
        "track", "track --source 99 (no such camera)",
        ("track", "--source", "99", "--out", "{tmp}/poses.csv"), names="camera 99",
    )  # fmt: skip
    yield Case(
        "type coercion", "a wrist file nested 5000 deep",
        ("model", "--alpha", "0.3", "--wrist", "{tmp}/deep.toml"),
        (("deep.toml", "x = " + "[" * 5000 + "]" * 5000 + "\n"),), names="nested too deeply",
    )  # fmt: skip
    for angles, names in (("[45.0, 45.0, -315.0, 45.0]", "one way only"),
                          ("[1e300, 135.0, 45.0, 315.0]", "angles_deg[0]")):  # fmt: skip
        wrist = (PRESETS / "default.toml").read_text()
        wrist = "\n".join(f"angles_deg = {angles}" if line.startswith("angles_deg") else line
                           for line in wrist.splitlines())  # fmt: skip
        yield Case(
            "type coercion", f"tendon angles {angles}",
            ("model", "--alpha", "0.3", "--wrist", "{tmp}/w.toml"), (("w.toml", wrist),),
            names=names,
        )  # fmt: skip
    yield Case(
        "unbounded cost", "twin --twin-set timestep=1e-12",
        ("twin", "export", "--twin-set", "timestep=1e-12", "--out", "{tmp}/t.xml"),
        names="twin.timestep",
    )  # fmt: skip
    ref = (
        "t,alpha\n0,0\n1,0.5\n",
        "t,alpha\n0,0\n1,nan\n",
        "t,alpha\n1,0\n0,0.5\n",
        "t\n0\n1\n",
        "t,alpha\n0,abc\n",
        "t,alpha\n0,0\n0,0.5\n",
        "t,alpha\n0,9\n1,9\n",
    )
    for i, text in enumerate(ref[1:]):
        yield Case(
            "silently ignored",
            f"simulate --reference-csv bad {i}",
            (*sim, "--reference-csv", "{tmp}/ref.csv"),
            (("ref.csv", text),),
            names="ref.csv",
        )
    yield Case(
        "silently ignored",
        "simulate --reference-csv valid",
        (*sim, "--reference-csv", "{tmp}/ref.csv"),
        (("ref.csv", ref[0]),),
        "parse",
    )
    yield Case(
        "unbounded cost",
        "reproduce --jobs 100000",
        (*BASE_ARGV["reproduce"], "--jobs", "100000"),
        names="--jobs",
    )
    yield Case(
        "unbounded cost", "simulate --duration 1e9", (*sim, "--duration", "1e9"), names="--duration"
    )
    yield Case(
        "unbounded cost", "run --duration 1e9", (*run, "--duration", "1e9"), names="--duration"
    )
    yield Case("unbounded cost", "run --rate 1e9", (*run, "--rate", "1e9"), names="--rate")
    yield Case(
        "unbounded cost",
        "render --blur 1e6",
        (*BASE_ARGV["render"], "--blur", "1e6"),
        names="--blur",
    )
    yield Case(
        "unbounded cost",
        "track --base-frames 1e9",
        (*BASE_ARGV["track"], "--base-frames", "1000000000"),
        names="--base-frames",
    )


def all_cases() -> list[Case]:
    """Every generated case, by unique id."""
    cases = [
        *numeric_cases(),
        *wrist_cases(),
        *controller_cases(),
        *yaml_cases(),
        *output_cases(),
        *identify_cases(),
        *track_cases(),
        *misc_cases(),
    ]
    # a case of a named class (track, ...) replaces the sweep's case of the same command line
    return list({c.id: c for c in cases}.values())


# ------------------------------------------------------------------------------ running


@dataclass
class Outcome:
    status: int | None
    out: str
    err: str
    new_files: list[str] = field(default_factory=list)
    exception: str = ""


def _fill(text: str, tmp: Path, assets: Path) -> str:
    return text.replace("{tmp}", str(tmp)).replace("{assets}", str(assets))


def prepare(case: Case, tmp: Path, assets: Path) -> tuple[list[str], set[str]]:
    """Write the case's files into ``tmp``; return its argv and the files present before."""
    for d in case.dirs:
        (tmp / d).mkdir(parents=True, exist_ok=True)
    for name, content in case.files:
        p = tmp / name
        p.parent.mkdir(parents=True, exist_ok=True)
        if content == "@frame":
            shutil.copy(assets / "frames" / "f0.png", p)
        elif isinstance(content, bytes):
            p.write_bytes(content)
        else:
            p.write_text(_fill(content, tmp, assets))
    before = {str(p) for p in tmp.rglob("*")}
    return [_fill(a, tmp, assets) for a in case.argv], before


def execute(case: Case, tmp: Path, assets: Path) -> Outcome:
    """Run one case in-process; stdout and stderr captured."""
    argv, before = prepare(case, tmp, assets)
    out, err = io.StringIO(), io.StringIO()
    status: int | None
    exc_text = ""
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            if case.expect == "parse":
                cli_main.build_parser().parse_args(argv)
                status = 0
            else:
                status = cli_main.main(argv)
        except SystemExit as exc:
            status = exc.code if isinstance(exc.code, int) else 2
        except BaseException as exc:  # a traceback: the test reports it
            import traceback

            status = None
            exc_text = "".join(traceback.format_exception(exc))
            err.write("Traceback (most recent call last):\n" + exc_text)
    new = sorted({str(p) for p in tmp.rglob("*")} - before)
    return Outcome(status, out.getvalue(), err.getvalue(), new, exc_text)


def verdict(case: Case, o: Outcome) -> str:
    """The verdict on one outcome: "clean", or what went wrong ("accepted", "traceback" ...)."""
    lines = o.err.strip().splitlines()
    if o.status is None or "Traceback" in o.err:
        return "traceback"
    if case.expect == "ok":
        return "clean" if o.status == 0 else f"failed {o.status}"
    if case.expect in ("accept", "parse"):
        if o.status == 0:
            return "clean"
        return "clean" if o.status in (1, 2) and len(lines) == 1 else f"failed {o.status}"
    if o.status == 0:
        return "accepted"
    if o.status != 2:
        return f"exit {o.status}"
    if len(lines) != 1:
        return "not one line"
    if case.names and case.names.lower() not in lines[0].lower():
        return "does not name the field"
    if o.new_files:
        return "left files"
    return "clean"


@pytest.fixture(scope="module")
def assets(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_assets(tmp_path_factory.mktemp("assets"))


def make_assets(root: Path) -> Path:
    """Valid inputs shared by the cases: two rendered frames, a trajectory log, a rig log."""
    frames = root / "frames"
    frames.mkdir(parents=True)
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        for i, a in enumerate(("0.2", "0.3")):
            code = cli_main.main(
                ["render", "--alpha", a, "--gamma", "0", "--out", str(frames / f"f{i}.png")]
            )
            assert code == 0
        (root / "log.csv").write_text(_log_text())
        code = cli_main.main(
            ["run", "--virtual", "--fast", "--duration", "1.5", "--log", str(root / "run.csv")]
        )
    assert (root / "run.csv").is_file()
    return root


CASES = all_cases()


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input(case: Case, assets: Path, tmp_path: Path) -> None:
    def hung(signum: int, frame: Any) -> None:
        raise TimeoutError(f"{case.id} still running after 60 s")

    old = signal.signal(signal.SIGALRM, hung)
    signal.alarm(60)  # a hang guard, not a timing assertion
    try:
        o = execute(case, tmp_path, assets)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    assert verdict(case, o) == "clean", (o.status, o.err[-2000:], o.new_files)


def test_every_numeric_option_is_range_checked() -> None:
    """No numeric option is a bare float/int: each one carries its physical range."""
    bare = [
        f"{name} {a.option_strings[-1]}"
        for name, p in subcommand_parsers()
        for a in p._actions
        if a.option_strings and a.type in (int, float)
    ]
    assert not bare
    options = set(numeric_options())
    assert len(options) > 30
    assert {("calibrate board", "--square"), ("calibrate base", "--marker-length")} <= options


def _run_forked(case: Case, root: Path, assets: Path, seconds: int) -> str:
    """Run a case in a child process (memory cap 4 GiB, ``seconds`` cap); its verdict."""
    import resource
    import tempfile

    tmp = Path(tempfile.mkdtemp(dir=root))
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(r)
        resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))
        signal.alarm(seconds)
        try:
            v = verdict(case, execute(case, tmp, assets))
        except BaseException:
            v = "traceback"
        os.write(w, v.encode())
        os._exit(0)
    os.close(w)
    data = b""
    while chunk := os.read(r, 1024):
        data += chunk
    os.close(r)
    _, status = os.waitpid(pid, 0)
    if not data:
        return (
            "hang"
            if os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGALRM
            else ("crash")
        )
    return data.decode()


def _run_here(case: Case, root: Path, assets: Path, seconds: int) -> str:
    """Run a case in this process (``seconds`` cap); its verdict."""
    import tempfile

    def hung(signum: int, frame: Any) -> None:
        raise TimeoutError

    signal.signal(signal.SIGALRM, hung)
    signal.alarm(seconds)
    try:
        return verdict(case, execute(case, Path(tempfile.mkdtemp(dir=root)), assets))
    except TimeoutError:
        return "hang"
    finally:
        signal.alarm(0)


def main(forked: bool) -> None:
    """Run every case (forked: each in a child with a memory cap, for code that may allocate
    terabytes) and print the counts tried / clean per class."""
    import tempfile
    from collections import Counter

    root = Path(tempfile.mkdtemp(prefix="softwrist-bad-input-"))
    assets = make_assets(root / "assets")
    tried: Counter[str] = Counter()
    clean: Counter[str] = Counter()
    kinds: dict[str, Counter[str]] = {c: Counter() for c in CLASSES}
    for case in CASES:
        v = (_run_forked if forked else _run_here)(case, root, assets, 20)
        tried[case.cls] += 1
        clean[case.cls] += v == "clean"
        kinds[case.cls][v] += 1
        if v != "clean":
            print(f"  {v:24s} {case.id}", file=sys.stderr)
    print(f"{'class':20s} {'tried':>6s} {'clean':>6s}  not clean")
    for c in CLASSES:
        bad = ", ".join(f"{k} {n}" for k, n in kinds[c].items() if k != "clean")
        print(f"{c:20s} {tried[c]:6d} {clean[c]:6d}  {bad}")
    print(f"{'total':20s} {sum(tried.values()):6d} {sum(clean.values()):6d}")
    shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    np.seterr(all="ignore")
    main(forked="--fork" in sys.argv)


# ------------------------------------------------------------ outcomes beyond the exit status


def test_track_flags_an_unreadable_image_and_goes_on(assets: Path, tmp_path: Path) -> None:
    frames = tmp_path / "frames"
    frames.mkdir()
    shutil.copy(assets / "frames" / "f0.png", frames / "a.png")
    (frames / "b.png").write_bytes(b"not a png")
    shutil.copy(assets / "frames" / "f1.png", frames / "c.png")
    out = tmp_path / "poses.csv"
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert cli_main.main(["track", "--source", str(frames), "--out", str(out)]) == 0
    rows = list(csv.DictReader(out.open()))
    assert [r["frame"] for r in rows] == ["0", "1", "2"]
    assert [r["detected"] for r in rows] == ["1", "0", "1"]
    assert rows[1]["alpha"] == "nan" and abs(float(rows[2]["alpha"]) - 0.3) < 5e-3
    assert "3 frames, 2 valid, 1 unreadable" in err.getvalue()


def test_identify_refuses_a_cut_log(tmp_path: Path) -> None:
    """A log cut short (a row without its last values) is refused, where the whole is fitted."""
    from softwrist.io.config import load_wrist
    from softwrist.io.identify import read_log

    text = _log_text()
    (tmp_path / "whole.csv").write_text(text)
    (tmp_path / "cut.csv").write_text(text[: text.rstrip("\n").rfind(",")])
    assert read_log(tmp_path / "whole.csv", load_wrist()).t.size == 400
    err = io.StringIO()
    argv = ["identify", "--log", str(tmp_path / "cut.csv"), "--out", str(tmp_path / "f.toml")]
    with contextlib.redirect_stderr(err):
        assert cli_main.main(argv) == 2
    assert err.getvalue().count("\n") == 1 and "1 row(s) have fewer values" in err.getvalue()
    assert not (tmp_path / "f.toml").exists()


def test_identify_reads_a_run_log(assets: Path) -> None:
    from softwrist.io.config import load_wrist
    from softwrist.io.identify import read_log
    from softwrist.io.rig_log import read_rig_log

    log = read_log(assets / "run.csv", load_wrist())
    rig = read_rig_log(assets / "run.csv")
    np.testing.assert_array_equal(log.t, rig.t)
    order = [list(rig.tendon_labels).index(k) for k in (1, 2, 5, 4)]
    np.testing.assert_array_equal(log.tensions, rig.tensions[:, order])


def test_gravity_on_false_string_no_longer_turns_gravity_on(tmp_path: Path) -> None:
    from softwrist.errors import ConfigError
    from softwrist.io.config import load_wrist

    doc = tomllib.loads((PRESETS / "default.toml").read_text())
    doc["wrist"]["gravity_on"] = False
    (tmp_path / "off.toml").write_text(_dump(doc))
    assert load_wrist(tmp_path / "off.toml").gravity_on is False
    doc["wrist"]["gravity_on"] = "false"
    (tmp_path / "str.toml").write_text(_dump(doc))
    with pytest.raises(ConfigError, match="gravity_on = 'false' must be true or false"):
        load_wrist(tmp_path / "str.toml")


def test_a_runtime_failure_exits_1_with_one_line(assets: Path, tmp_path: Path) -> None:
    """A base marker that is never seen is a failure of the data, not of the command line."""
    base = tmp_path / "base.yaml"
    eye = "1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1"
    head = "base_marker_id: 7\nbase_marker_length: 0.03\n"
    base.write_text(_matrix_yaml("base_T_marker", eye, extra=head))
    err = io.StringIO()
    argv = ["track", "--source", str(assets / "frames"), "--base", str(base),
            "--out", str(tmp_path / "p.csv")]  # fmt: skip
    with contextlib.redirect_stderr(err):
        assert cli_main.main(argv) == 1
    assert (
        err.getvalue().count("\n") == 1 and "base marker 7 seen in only 0 frames" in err.getvalue()
    )


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["simulate", "--plant-set", "kb", "--no-plots"], "--plant-set 'kb'"),
        (["run", "--virtual", "--fast", "--ts", "nan"], "argument --ts"),
        (["model", "--alpha", "1e308"], "argument --alpha"),
        (["render", "--alpha", "0.3", "--gamma", "0", "--out", "/dev/full"], "--out /dev/full"),
    ],
)
def test_through_a_real_process(argv: list[str], fragment: str, tmp_path: Path) -> None:
    import subprocess

    proc = subprocess.run([sys.executable, "-m", "softwrist.cli.main", *argv], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120, check=False)  # fmt: skip
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and fragment in proc.stderr, proc.stderr
    assert not list(tmp_path.iterdir())


def test_a_factory_that_exits_is_reported(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The user's factory calls sys.exit: one line naming it, exit 2 (it was exit 3, silent)."""
    (tmp_path / "softwrist_exit_factory.py").write_text(
        "def make(**kw):\n    raise SystemExit(3)\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    argv = ["run", "--virtual", "--fast", "--duration", "0.2", "--log", str(tmp_path / "r.csv"),
            "--design", "softwrist_exit_factory:make"]  # fmt: skip
    assert cli_main.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "SystemExit: 3" in err and "softwrist_exit_factory" in err
    assert not (tmp_path / "r.csv").exists()
