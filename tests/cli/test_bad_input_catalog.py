"""The bad-input catalog: a table of cases by category, each run through the real command line.

Where ``test_bad_input.py`` generates its cases (every numeric option, every preset field), this
catalog lists them by what a user hands the program: wrist files, tendon layouts, plant and twin
settings, campaign specs, camera, calibration and track sources, logs for ``identify``, export
options, run options, and signals. Each case runs in-process through
:func:`softwrist.cli.main.main` (the signals in a real process, by a real signal) and must end
as its row says: exit status 2 with one line on stderr naming the bad thing, no traceback and
no file left behind (a signal: 128 + the signal, one line).

``python benchmarks/bad_inputs.py`` runs the catalog and prints the counts per category with
their outcomes.
"""

from __future__ import annotations

import json
import os
import signal
import struct
import subprocess
import sys
import time
import zlib
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from test_bad_input import PRESETS, Case, _cut_row, _log_text, execute, make_assets, verdict
from test_run_cli import messages

CATEGORIES = (
    "wrist files",
    "tendon layouts",
    "plant/twin settings",
    "campaign specs",
    "camera/calibration/track sources",
    "logs for identify",
    "export options",
    "run options",
    "tac options",
    "signals",
)

DEFAULT_WRIST = (PRESETS / "default.toml").read_text()
MODEL = ("model", "--alpha", "0.3", "--wrist", "{tmp}/w.toml")
RUN = ("run", "--virtual", "--fast", "--duration", "0.3", "--log", "{tmp}/run.csv")
SIM = ("simulate", "--out", "{tmp}/sim", "--no-plots", "--duration", "0.3")
TWIN = ("twin", "export", "--out", "{tmp}/t.xml")
TRACK = ("track", "--source", "{tmp}/frames", "--out", "{tmp}/poses.csv")
IDENTIFY = ("identify", "--log", "{tmp}/log.csv", "--out", "{tmp}/fit.toml")
EXPORT = ("export", "--design", "paper", "--out", "{tmp}/exp")
CAMPAIGN = ("campaign", "{tmp}/spec.toml", "--out", "{tmp}/camp", "--no-progress")
TAC = ("tac", "--trials", "1", "--workers", "1", "--out", "{tmp}/tac", "--no-plots")


def wrist(key: str, value: str) -> str:
    """The default wrist file with the line of ``key`` set to ``value`` ("" drops it)."""
    lines = []
    for line in DEFAULT_WRIST.splitlines():
        if line.split("=")[0].strip() == key:
            if value:
                lines.append(f"{key} = {value}")
            continue
        lines.append(line)
    return "\n".join(lines) + "\n"


def png(width: int, height: int) -> bytes:
    """A PNG header that claims ``width`` x ``height`` pixels, with a tiny image body."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    head = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    body = zlib.compress(b"\0" * 64)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", head) + chunk(b"IDAT", body) + chunk(b"IEND", b"")


def _matrix(key: str, values: list[float], rows: int, cols: int) -> str:
    data = ", ".join(repr(v) for v in values)
    return (
        f"{key}: !!opencv-matrix\n   rows: {rows}\n   cols: {cols}\n   dt: d\n   data: [ {data} ]\n"
    )


def base_yaml(t: tuple[float, float, float], key: str = "camera_T_base") -> str:
    m = [1.0, 0, 0, t[0], 0, 1.0, 0, t[1], 0, 0, 1.0, t[2], 0, 0, 0, 1.0]
    return "%YAML:1.0\n---\n" + _matrix(key, m, 4, 4)


def camera_yaml(fx: float = 615.0, width: int = 640, dist: int = 5) -> str:
    k = [fx, 0.0, 319.5, 0.0, 615.0, 239.5, 0.0, 0.0, 1.0]
    return (f"%YAML:1.0\n---\nimage_width: {width}\nimage_height: 480\n"
            + _matrix("camera_matrix", k, 3, 3)
            + _matrix("distortion_coefficients", [0.0] * dist, 1, dist))  # fmt: skip


# --------------------------------------------------------------------------------- the table


#: Lines of the default wrist file changed: (key, value, what the error names).
WRIST_LINES = (
    ("length_m", "-0.075", "length"),
    ("length_m", "nan", "length"),
    ("length_m", '"long"', "length"),
    ("disc_positions_m", "[0.030, 0.015, 0.045, 0.060, 0.075]", "disc_positions"),
    ("disc_positions_m", "[]", "disc_positions"),
    ("disc_positions_m", "[0.015, 0.030, 0.045, 0.060, 0.5]", "disc_positions"),
    ("disc_mass_kg", "-0.006", "disc_mass"),
    ("disc_mass_kg", "1e6", "disc_mass"),
    ("disc_radius_m", "0.0", "disc_radius"),
    ("disc_inertia_x_kg_m2", "-1e-7", "disc_inertia_x"),
    ("backbone_mass_kg", "inf", "backbone_mass"),
    ("stiffness_N_m_per_rad", "0.0", "stiffness"),
    ("stiffness_N_m_per_rad", "-0.5", "stiffness"),
    ("stiffness_N_m_per_rad", "1e9", "stiffness"),
    ("stiffness_N_m_per_rad", "true", "stiffness"),
    ("damping_ratio", "-0.1", "damping_ratio"),
    ("damping_ratio", "100.0", "damping_ratio"),
    ("gravity_m_s2", "[0.0, -9.81]", "gravity"),
    ("gravity_m_s2", "[0.0, -1e9, 0.0]", "gravity"),
    ("gravity_on", '"false"', "gravity_on"),
    ("gravity_on", "1", "gravity_on"),
    ("variant", '"other"', "variant"),
    ("enabled", '"yes"', "payload.enabled"),
)

#: Lines of its [tendons] table changed: (key, value, what the error names).
TENDON_LINES = (
    ("angles_deg", "[45.0, 45.0, 45.0, 45.0]", "one way only"),
    ("angles_deg", "[45.0, 45.0, -315.0, 45.0]", "one way only"),
    ("angles_deg", "[1e300, 135.0, 45.0, 315.0]", "angles_deg[0]"),
    ("angles_deg", "[nan, 135.0, 45.0, 315.0]", "angles_deg"),
    ("angles_deg", "[225.0, 135.0, 45.0]", "one per tendon"),
    ("angles_deg", '["a", 135.0, 45.0, 315.0]', "angles_deg"),
    ("angles_deg", "[]", "angles"),
    ("labels", "[1, 1, 5, 4]", "labels"),
    ("labels", "[-1, 2, 5, 4]", "labels"),
    ("labels", "[1.5, 2, 5, 4]", "labels"),
    ("labels", "[1, 2, 5]", "labels"),
    ("radius_m", "0.0", "radius"),
    ("radius_m", "0.05", "radius"),
    ("radius_m", "-0.015", "radius"),
    ("tension_min_N", "40.0", "tension"),
    ("tension_max_N", "-1.0", "tension_max"),
    ("tension_max_N", "1e9", "tension_max"),
    ("mass_kg", "-1.0", "mass"),
)


#: Lines of a [sensors] table (docs/sensors.md): (line, what the error names).
SENSOR_TABLES = (
    ('imus = ["wrist"]', "sensors.imus"),
    ('part = "BMI999"', "sensors.part"),
    ("gyro_full_scale_dps = 300", "sensors.gyro_full_scale_dps"),
    ("odr_hz = 1e9", "sensors.odr_hz"),
    ("hand_offset_m = [0.0, 0.0]", "sensors.hand_offset_m"),
    ("load_cell_rate_hz = 40", "sensors.load_cell_rate_hz"),
)


def _line_cases(cat: str, rows: tuple[tuple[str, str, str], ...]) -> Iterator[Case]:
    """A ``model --wrist`` case per changed line of the default wrist file."""
    for key, value, names in rows:
        yield Case(cat, f"{cat}: {key} = {value}", MODEL, (("w.toml", wrist(key, value)),),
                   names=names)  # fmt: skip


def wrist_file_cases() -> Iterator[Case]:
    cat = "wrist files"
    yield from _line_cases(cat, WRIST_LINES)
    for label, text, names in (
        ("unknown key", DEFAULT_WRIST.replace("[wrist]\n", "[wrist]\ncolour = 1\n"), "colour"),
        ("unknown table", DEFAULT_WRIST + "\n[motor]\nx = 1\n", "motor"),
        ("not TOML", "length_m = = 3\n", "w.toml"),
        ("binary", bytes(range(256)), "w.toml"),
        ("nested 3000 deep", "x = " + "[" * 3000 + "]" * 3000 + "\n", "nested too deeply"),
        ("a string for a table", 'wrist = "x"\n', "wrist"),
        (
            "payload COM 5 m behind",
            DEFAULT_WRIST.replace("enabled = false", "enabled = true").replace(
                "com_offset_m = 0.05", "com_offset_m = -5.0"
            ),
            "com_offset",
        ),
    ):
        yield Case(cat, f"wrist file {label}", MODEL, (("w.toml", text),), names=names)
    for table, names in SENSOR_TABLES:  # docs/sensors.md: any command reading the file fails
        yield Case(cat, f"wrist file [sensors] {table}", MODEL,
                   (("w.toml", f"{DEFAULT_WRIST}\n[sensors]\n{table}\n"),), names=names)  # fmt: skip
    yield Case(cat, "wrist file missing", MODEL, names="w.toml")
    yield Case(cat, "wrist file is a folder", MODEL, dirs=("w.toml",), names="w.toml")


def tendon_cases() -> Iterator[Case]:
    yield from _line_cases("tendon layouts", TENDON_LINES)


def plant_twin_cases() -> Iterator[Case]:
    cat = "plant/twin settings"
    for item, names in (
        ("kb", "plant-set"),
        ("kb=", "plant-set"),
        ("=0.4", "plant-set"),
        ("kb=nan", "kb"),
        ("kb=-1", "stiffness"),
        ("kb=1e308", "stiffness"),
        ("zeta=abc", "zeta"),
        ("colour=red", "colour"),
        ("gravity_on=maybe", "gravity_on"),
        ("gravity_on=yes", "gravity_on"),
        ("gravity_on=1", "gravity_on"),
        ("length=0.01", "length"),
        ("payload_mass=-0.1", "payload"),
    ):
        yield Case(cat, f"simulate --plant-set {item}", (*SIM, f"--plant-set={item}"),
                   names=names)  # fmt: skip
    for item, names in (
        ("solid_disc_inertia=yes", "solid_disc_inertia"),
        ("solid_disc_inertia=1", "solid_disc_inertia"),
        ("disc_contact=off", "disc_contact"),
        ("timestep=1e-12", "twin.timestep"),
        ("timestep=nan", "timestep"),
        ("timestep=1", "twin.timestep"),
        ("friction=-0.1", "twin.friction"),
        ("friction=abc", "friction"),
        ("stiffness_scale=0", "twin.stiffness_scale"),
        ("stiffness_spread=0.95", "twin.stiffness_spread"),
        ("seed=-1", "seed"),
        ("seed=1.5", "seed"),
        ("torsion_ratio=0", "twin.torsion_ratio"),
        ("tendon_slack=1", "twin.tendon_slack"),
        ("disc_thickness=0", "twin.disc_thickness"),
        ("integrator=euler", "integrator"),
        ("mass=1", "mass"),
    ):
        yield Case(cat, f"twin --twin-set {item}", (*TWIN, "--twin-set", item), names=names)
    yield Case(cat, "twin --twin without a preset name", (*TWIN, "--twin", "nope"),
               names="--twin")  # fmt: skip
    yield Case(cat, "simulate --twin-set without --plant twin",
               (*SIM, "--twin-set", "friction=0.1"), names="--twin-set")  # fmt: skip
    yield Case(cat, "simulate --forearm with an unknown motion",
               (*SIM, "--preset", "ideal", "--forearm", "flail"), names="flail")  # fmt: skip
    yield Case(cat, "simulate --forearm on the paper's loop",
               (*SIM, "--forearm", "walking"), names="--forearm")  # fmt: skip
    for value, names in (("0", "--gyro-damping"), ("1.5", "--gyro-damping"),
                         ("nan", "--gyro-damping"), ("abc", "--gyro-damping")):  # fmt: skip
        yield Case(cat, f"simulate --gyro-damping {value}",
                   (*SIM, "--preset", "ideal", "--payload", "--gyro-damping", value),
                   names=names)  # fmt: skip
    yield Case(cat, "simulate --gyro-damping without the hand",
               (*SIM, "--preset", "ideal", "--gyro-damping"), names="--payload")  # fmt: skip
    yield Case(cat, "simulate --gyro-damping on the paper's loop",
               (*SIM, "--payload", "--gyro-damping"), names="--preset rig")  # fmt: skip
    yield Case(cat, "simulate --gyro-damping with a planar design",
               (*SIM, "--preset", "ideal", "--payload", "--design", "paper", "--gyro-damping"),
               names="robust")  # fmt: skip
    yield Case(cat, "simulate --feedback with an unknown source",
               (*SIM, "--preset", "rig", "--payload", "--feedback", "lidar"),
               names="--feedback")  # fmt: skip
    yield Case(cat, "simulate --feedback imu without the hand",
               (*SIM, "--preset", "rig", "--feedback", "imu"), names="--payload")  # fmt: skip
    yield Case(cat, "simulate --feedback imu on an ideal tension source",
               (*SIM, "--preset", "ideal", "--payload", "--feedback", "imu"),
               names="--preset rig")  # fmt: skip
    yield Case(cat, "simulate --feedback imu on the paper's loop",
               (*SIM, "--payload", "--feedback", "imu"), names="--preset rig")  # fmt: skip
    yield Case(cat, "simulate --feedback imu on a moving CC plant",
               (*SIM, "--preset", "rig", "--payload", "--feedback", "imu", "--forearm",
                "walking"), names="--plant twin")  # fmt: skip
    yield Case(cat, "simulate --feedback imu with one IMU",
               (*SIM, "--preset", "rig", "--payload", "--feedback", "imu", "--wrist",
                "{tmp}/w.toml"), (("w.toml", f'{DEFAULT_WRIST}\n[sensors]\nimus = ["hand"]\n'),),
               names="sensors.imus")  # fmt: skip
    yield Case(cat, "simulate --mode with an unknown mode",
               (*SIM, "--preset", "ideal", "--mode", "level"), names="--mode")  # fmt: skip
    yield Case(cat, "simulate --gravity-ff on the paper's loop",
               (*SIM, "--gravity-ff"), names="--gravity-ff")  # fmt: skip
    yield Case(cat, "simulate --gravity-ff with the paper's design",
               (*SIM, "--preset", "ideal", "--design", "paper", "--gravity-ff"),
               names="--gravity-ff")  # fmt: skip


SPEC_HEAD = 'preset = "ideal"\ndesigns = ["robust"]\nduration_s = 0.3\n'


def campaign_cases() -> Iterator[Case]:
    cat = "campaign specs"
    sobol = '\n[sample]\nmethod = "sobol"\nn = 64\n'
    for label, text, names in (
        ("grid kb negative", "[grid]\nkb = [0.5, -0.5]", "grid.kb = -0.5"),
        ("grid stiffness 2000", "[grid]\nstiffness = [2000.0]", "grid.stiffness"),
        ("grid inertia_scale 0", "[grid]\ninertia_scale = [0.0]", "grid.inertia_scale"),
        ("grid stiffness_scale -1", "[grid]\nstiffness_scale = [-1.0]", "grid.stiffness_scale"),
        ("grid zeta 11", "[grid]\nzeta = [11.0]", "grid.zeta"),
        ("grid length 0.01", "[grid]\nlength = [0.01]", "grid.length"),
        ("grid payload_mass negative", "[grid]\npayload_mass = [-0.1]", "grid.payload_mass"),
        ("grid a string", '[grid]\nkb = ["soft"]', "kb"),
        ("grid empty list", "[grid]\nkb = []", "kb"),
        ("grid unknown name", "[grid]\ncolour = [1.0]", "colour"),
        (
            "distribution low end",
            "[distributions]\nkb = { uniform = [-0.5, 0.5] }" + sobol,
            "distributions.kb",
        ),
        ("distribution unknown", "[distributions]\nkb = { cauchy = [0.5, 0.1] }" + sobol, "kb"),
        ("duration 1e9", "@duration_s = 1e9", "duration_s"),
        (
            "motion duration 0",
            'motions = [{ motion = "ulnar", duration_s = 0.0 }]',
            "motions[0].duration_s",
        ),
        ("unknown motion", 'motions = ["sideways"]', "sideways"),
        ("sobol n 1e12", '[sample]\nmethod = "sobol"\nn = 1e12', "n"),
        (
            "grid of 4.7e10 runs",
            "[grid]\n"
            + "\n".join(
                f"{k} = [{', '.join(f'{lo + i * (hi - lo) / 60:.4f}' for i in range(60))}]"
                for k, lo, hi in (
                    ("stiffness_scale", 0.5, 1.5),
                    ("inertia_scale", 0.5, 1.5),
                    ("kb", 0.2, 0.8),
                    ("zeta", 0.0, 0.5),
                    ("length", 0.06, 0.09),
                    ("payload_mass", 0.0, 0.5),
                )
            ),
            "runs",
        ),
        ("unknown method", '[sample]\nmethod = "latin"\nn = 8', "latin"),
        ("study grid kb 0", "[[study]]\nname = 'a'\n[study.grid]\nkb = [0.0]", "study[0].grid.kb"),
        ("unknown key", "colour = 1", "colour"),
    ):
        head = SPEC_HEAD
        if text.startswith("@"):  # a line of the head changed
            text = text[1:]
            head = "\n".join(x for x in head.splitlines() if x.split(" =")[0] not in text) + "\n"
        yield Case(cat, f"campaign spec {label}", CAMPAIGN, (("spec.toml", head + text + "\n"),),
                   names=names)  # fmt: skip
    for label, text, names in (
        ("not TOML", "preset = = 1\n", "spec.toml"),
        ("binary", bytes(range(256)), "spec.toml"),
        ("unknown design", 'preset = "ideal"\ndesigns = ["magic"]\n', "magic"),
        ("unknown preset", 'preset = "moon"\ndesigns = ["robust"]\n', "moon"),
    ):
        yield Case(cat, f"campaign spec {label}", CAMPAIGN, (("spec.toml", text),), names=names)
    tac = 'designs = ["robust"]\n[tac]\ntrials = 2\n'
    for label, text, names in (
        ("tac trials 0", 'designs = ["robust"]\n[tac]\ntrials = 0', "tac.trials"),
        ("tac unknown key", tac + "targets = 3", "tac.targets"),
        ("tac plant cc-c", tac + 'plants = ["cc-c"]', "tac.plants"),
        ("tac distance 50 deg", tac + "distances_deg = [20, 50]", "tac.distances_deg"),
        ("tac size 0", tac + "sizes_deg = [0]", "tac.sizes_deg"),
        ("tac timeout below dwell", tac + "dwell_s = 2.0\ntimeout_s = 1.0", "timeout_s"),
        ("tac unknown user", tac + 'user = "expert"', "tac.user"),
        ("tac with motions", 'motions = ["ulnar"]\n' + tac, "motions"),
        ("tac on the ideal preset", 'preset = "ideal"\n' + tac, "preset"),
        ("tac of 2e6 trials", 'designs = ["robust", "paper"]\n[tac]\ntrials = 1000000', "runs"),
        ("tac grid user_gain 500", tac + "[grid]\nuser_gain = [1.0, 500.0]", "grid.user_gain"),
        ("tac grid user_cv -0.1", tac + "[grid]\nuser_cv = [-0.1]", "grid.user_cv"),
        ("tac grid user_ unknown", tac + "[grid]\nuser_mood = [1.0]", "user_mood"),
        ("tac grid kb negative", tac + "[grid]\nkb = [-0.5]", "grid.kb = -0.5"),
        ("tac distribution user_delay below 0",
         tac + "[distributions]\nuser_delay = { uniform = [-0.1, 0.1] }\n[sample]\nn = 4",
         "distributions.user_delay"),
        ("user_gain without [tac]", SPEC_HEAD + "[grid]\nuser_gain = [1.0]", "user_gain"),
    ):  # fmt: skip
        yield Case(cat, f"campaign spec {label}", CAMPAIGN, (("spec.toml", text + "\n"),),
                   names=names)  # fmt: skip
    yield Case(cat, "campaign spec missing", CAMPAIGN, names="spec.toml")
    yield Case(cat, "campaign --scheduler plain TCP off this machine",
               (*CAMPAIGN, "--scheduler", "tcp://192.0.2.7:8786"),
               (("spec.toml", SPEC_HEAD),), names="plain TCP")  # fmt: skip
    yield Case(cat, "campaign --scheduler ws://", (*CAMPAIGN, "--scheduler", "ws://127.0.0.1:1"),
               (("spec.toml", SPEC_HEAD),), names="ws")  # fmt: skip
    yield Case(cat, "campaign --insecure without --scheduler", (*CAMPAIGN, "--insecure"),
               (("spec.toml", SPEC_HEAD),), names="--insecure")  # fmt: skip


def source_cases() -> Iterator[Case]:
    cat = "camera/calibration/track sources"
    frames: dict[str, tuple[tuple[str, str | bytes], ...]] = {
        "text files named .png": (("frames/a.png", "hello\n"), ("frames/b.png", "x\n")),
        "only text files": (("frames/a.txt", "hello\n"),),
        "empty files": (("frames/a.png", b""), ("frames/b.jpg", b"")),
        "truncated PNGs": (("frames/a.png", "@cut"), ("frames/b.png", "@cut")),
        "a PNG of bad CRC": (("frames/a.png", "@crc"),),
        "a JPEG without its end": (("frames/a.jpg", b"\xff\xd8\xff\xe0" + b"\0" * 200),),
        "a PNG claiming 100000 x 100000 px": (("frames/a.png", png(100000, 100000)),),
        "a huge PNG among good ones": (("frames/a.png", "@frame"),
                                       ("frames/b.png", png(30000, 30000))),
        "a BMP claiming 1e5 x 1e5 px": (("frames/a.bmp", b"BM" + b"\0" * 16
                                          + struct.pack("<ii", 100000, 100000) + b"\0" * 40),),
    }  # fmt: skip
    for label, files in frames.items():
        names = "pixels" if "claiming" in label or "huge" in label else "frames"
        yield Case(cat, f"track folder: {label}", TRACK, files, names=names)
    behind = (("base.yaml", base_yaml((0.0, 0.0, -0.3))),)
    yield Case(cat, "track base behind the camera", (*TRACK, "--base", "{tmp}/base.yaml"),
               (("frames/a.png", "@frame"), *behind), names="behind the camera")  # fmt: skip
    yield Case(cat, "track base in the camera's plane", (*TRACK, "--base", "{tmp}/base.yaml"),
               (("frames/a.png", "@frame"), ("base.yaml", base_yaml((0.1, 0.0, 0.0)))),
               names="behind the camera")  # fmt: skip
    yield Case(cat, "track base_T_camera behind", (*TRACK, "--base", "{tmp}/base.yaml"),
               (("frames/a.png", "@frame"), ("base.yaml", base_yaml((0, 0, 0.3), "base_T_camera"))),
               names="behind the camera")  # fmt: skip
    yield Case(cat, "run base behind the camera", (*RUN, "--base", "{tmp}/base.yaml"), behind,
               names="behind the camera")  # fmt: skip
    yield Case(cat, "track --source 99 (no camera)", ("track", "--source", "99", "--out",
               "{tmp}/p.csv"), names="camera 99")  # fmt: skip
    yield Case(cat, "track --source missing", TRACK, names="frames")
    yield Case(cat, "track --source a non-video", ("track", "--source", "{tmp}/v.mp4", "--out",
               "{tmp}/p.csv"), (("v.mp4", b"\0" * 100),), names="v.mp4")  # fmt: skip
    for label, text, names in (
        ("fx negative", camera_yaml(fx=-615.0), "camera_matrix"),
        ("width 0", camera_yaml(width=0), "image_width"),
        ("3 distortion terms", camera_yaml(dist=3), "distortion"),
        ("not YAML", "%YAML:1.0\n---\n: : :\n", "calib.yaml"),
        ("empty", "", "calib.yaml"),
    ):
        yield Case(cat, f"track --calib {label}", (*TRACK, "--calib", "{tmp}/calib.yaml"),
                   (("frames/a.png", "@frame"), ("calib.yaml", text)), names=names)  # fmt: skip
    for label, text, names in (
        ("marker id -1", "%YAML:1.0\n---\nmarker_id: -1\n", "marker"),
        ("marker id 1.5", "%YAML:1.0\n---\nmarker_id: 1.5\n", "marker id"),
    ):
        yield Case(cat, f"track --marker {label}", (*TRACK, "--marker", "{tmp}/m.yaml"),
                   (("frames/a.png", "@frame"), ("m.yaml", text)), names=names)  # fmt: skip
    calib = ("calibrate", "camera", "--images", "{tmp}/frames", "--board", "9x6", "--square",
             "0.02", "--out", "{tmp}/camera.yaml")  # fmt: skip
    yield Case(cat, "calibrate camera on truncated images", calib,
               (("frames/a.png", "@cut"),), names="a.png")  # fmt: skip
    yield Case(cat, "calibrate camera on a huge PNG", calib,
               (("frames/a.png", png(100000, 100000)),), names="pixels")  # fmt: skip
    yield Case(cat, "calibrate camera on an empty folder", calib, dirs=("frames",),
               names="frames")  # fmt: skip


def identify_cases() -> Iterator[Case]:
    cat = "logs for identify"
    good = _log_text()
    cut = good[: good.rstrip("\n").rfind(",")]
    for label, text, names in (
        ("empty", "", "log.csv"),
        ("header only", "t,alpha,gamma,F1,F2,F4,F5\n", "log.csv"),
        ("last row cut in half", cut, "truncated"),
        ("a row missing a column", _cut_row(good, 100), "truncated"),
        ("two rows missing columns", _cut_row(_cut_row(good, 10), 20), "2 row(s)"),
        ("a row with an extra value", good.replace("\n0.5,", "\n0.5,1,", 1), "row"),
        ("binary", bytes(range(256)) * 20, "log.csv"),
        ("latin-1", b"t,alpha,gamma,F1,F2,F4,F5\n" + b"\xe9\xe8,1\n" * 30, "log.csv"),
        ("NUL bytes", good[:200] + "\0" + good[200:], "NUL"),
        ("missing F5", good.replace(",F5", ",G5"), "F5"),
        ("nan value", good.replace("\n0.5,", "\nnan,", 1), "log.csv"),
        ("text value", good.replace("\n0.5,", "\nabc,", 1), "log.csv"),
        ("10 rows", _log_text(rows=10), "rows"),
        ("never moves", _log_text(alpha=lambda t: 0.0), "move"),
        ("time backwards", good.replace("\n0.5,", "\n0.1,", 1), "time"),
    ):
        yield Case(cat, f"identify log {label}", IDENTIFY, (("log.csv", text),), names=names)
    yield Case(cat, "identify log missing", IDENTIFY, names="log.csv")
    yield Case(cat, "identify log is a folder", IDENTIFY, dirs=("log.csv",), names="log.csv")
    yield Case(cat, "identify --window 1e9", (*IDENTIFY, "--window", "1e9"),
               (("log.csv", good),), names="--window")  # fmt: skip


def export_cases() -> Iterator[Case]:
    cat = "export options"
    for label, extra, files, names in (
        ("--gamma nan", ("--gamma", "nan"), (), "--gamma"),
        ("--gamma 1e9", ("--gamma", "1e9"), (), "--gamma"),
        ("--precision quad", ("--precision", "quad"), (), "--precision"),
        ("--preset moon", ("--preset", "moon"), (), "--preset"),
        ("--wrist missing", ("--wrist", "{tmp}/none.toml"), (), "none.toml"),
        (
            "--wrist bad",
            ("--wrist", "{tmp}/w.toml"),
            (("w.toml", wrist("stiffness_N_m_per_rad", "-1.0")),),
            "stiffness",
        ),
        ("--controller missing", ("--controller", "{tmp}/c.toml"), (), "c.toml"),
        ("--controller not TOML", ("--controller", "{tmp}/c.toml"), (("c.toml", "= ="),), "c.toml"),
    ):
        yield Case(cat, f"export {label}", (*EXPORT, *extra), files, names=names)
    base = ("export", "--design", "paper")
    for label, out, files, names in (
        ("--out under a file", "{tmp}/afile/x", (("afile", "x"),), "--out"),
        ("--out in /proc", "/proc/softwrist-x", (), "--out"),
        ("--out a file", "{tmp}/afile", (("afile", "x"),), "--out"),
    ):
        yield Case(cat, f"export {label}", (*base, "--out", out), files, names=names)
    yield Case(cat, "export --design unknown", ("export", "--design", "magic", "--out",
               "{tmp}/exp"), names="--design")  # fmt: skip


def run_option_cases() -> Iterator[Case]:
    cat = "run options"
    for extra, names in (
        (("--duration", "0"), "--duration"),
        (("--duration", "-1"), "--duration"),
        (("--duration", "1e9"), "--duration"),
        (("--duration", "nan"), "--duration"),
        (("--rate", "0"), "--rate"),
        (("--rate", "1e9"), "--rate"),
        (("--ts", "nan"), "--ts"),
        (("--target", "10"), "--target"),
        (("--target", "nan"), "--target"),
        (("--seed", "-1"), "--seed"),
        (("--seed", "4294967296"), "--seed"),
        (("--seed", "1.5"), "--seed"),
        (("--motion", "sideways"), "--motion"),
        (("--occlude", "2:1"), "--occlude"),
        (("--occlude", "a:b"), "--occlude"),
        (("--occlude", "nan:1"), "--occlude"),
        (("--plant-set", "kb=-1"), "stiffness"),
        (("--plant", "moon"), "--plant"),
        (("--design", "math:sqrt"), "math:sqrt"),
        (("--design", "../../etc:passwd"), "../../etc:passwd"),
        (("--design", "nope.nothing:f"), "nope.nothing"),
        (("--wrist", "{tmp}/none.toml"), "none.toml"),
        (("--camera-rate", "0"), "--camera-rate"),
        (("--twin-set", "friction=0.1"), "--twin-set"),
    ):
        yield Case(cat, f"run {' '.join(extra)}", (*RUN, *extra), names=names)
    yield Case(cat, "run --log in a missing folder", ("run", "--virtual", "--fast", "--log",
               "{tmp}/no/such/run.csv"), names="--log")  # fmt: skip
    yield Case(cat, "run --log an earlier run's", RUN, (("run.csv", "t\n0\n"),),
               names="exists")  # fmt: skip
    yield Case(cat, "run --plant-set on hardware", ("run", "--port", "{tmp}/tty", "--log",
               "{tmp}/run.csv", "--plant-set", "kb=0.4"), names="--plant-set")  # fmt: skip
    for extra, names in (
        (("--live", "moon"), "--live"),
        (("--live", "file:"), "--live"),
        (("--live", "ros:node"), "--live"),
        (("--live", "file:{tmp}/none.csv"), "none.csv"),
        (("--live", "serial:{tmp}/tty"), "--fast"),
        (("--live", "ros"), "--fast"),
    ):
        yield Case(cat, f"run {' '.join(extra)}", (*RUN, *extra), names=names)
    for label, text, names in (
        ("without its header", "0,pose,0,0\n", "header"),
        ("with a NaN time", "t,kind,ux,uy\nnan,pose,0,0\n", "t = 'nan'"),
        ("with time going back", "t,kind,ux,uy\n1,pose,0,0\n0,pose,0,0\n", ":3: t = 0 s"),
        ("with an unknown kind", "t,kind,ux,uy\n0,jump,0,0\n", "kind 'jump'"),
        ("with a pose beyond pi/2", "t,kind,ux,uy\n0,pose,3,0\n", "ux = 3 rad"),
        ("with a huge rate", "t,kind,ux,uy\n0,velocity,0,1e308\n", "uy = 1e+308 rad/s"),
        ("with a missing field", "t,kind,ux,uy\n0,pose,0\n", "3 fields"),
    ):
        yield Case(cat, f"run --live file: {label}", (*RUN, "--live", "file:{tmp}/cmd.csv"),
                   (("cmd.csv", text),), names=names)  # fmt: skip
    for extra in (("--target", "0.3"), ("--start", "1"), ("--move-time", "2"),
                  ("--alpha-max", "0.03")):  # fmt: skip
        yield Case(cat, f"run --live file: with {extra[0]}", (*RUN, "--live",
                   "file:{tmp}/cmd.csv", *extra), (("cmd.csv", "t,kind,ux,uy\n0,pose,0,0\n"),),
                   names=extra[0])  # fmt: skip


def tac_cases() -> Iterator[Case]:
    cat = "tac options"
    for extra, names in (
        (("--design", "nope"), "nope"),
        (("--design", "all", "--design", "nope"), "nope"),
        (("--plant", "moon"), "--plant"),
        (("--twin", "ideal"), "--plant twin"),
        (("--twin-set", "friction=0.1"), "--plant twin"),
        (("--plant", "twin", "--twin-set", "friction=-1"), "twin.friction"),
        (("--trials", "0"), "--trials"),
        (("--trials", "1.5"), "--trials"),
        (("--distances", "50"), "--distances"),
        (("--distances", "15,abc"), "--distances"),
        (("--distances", "0"), "--distances"),
        (("--sizes", "nan"), "--sizes"),
        (("--sizes", "30"), "--sizes"),
        (("--dwell", "-1"), "--dwell"),
        (("--timeout", "0"), "--timeout"),
        (("--timeout", "1e9"), "--timeout"),
        (("--dwell", "2", "--timeout", "1"), "--timeout"),
        (("--seed", "-1"), "--seed"),
        (("--workers", "0"), "--workers"),
        (("--user", "slow"), "--user"),
        (("--user", "{tmp}/none.toml"), "none.toml"),
        (("--wrist", "{tmp}/none.toml"), "none.toml"),
    ):
        yield Case(cat, f"tac {' '.join(extra)}", (*TAC, *extra), names=names)
    for body, names in (
        ("effort = 2.0\n", "user.effort"),
        ("effort = nan\n", "user.effort"),
        ("effort = '0.5'\n", "user.effort"),
        ("effort = true\n", "user.effort"),
        ("colour = 1\n", "colour"),
        ("[decoder]\ngain = 0\n", "decoder.gain"),
        ("[decoder]\ndelay = 5\n", "decoder.delay"),
        ("[decoder]\nwindow = 1\n", "decoder.window"),
        ("[emg]\ncv = -0.1\n", "emg.cv"),
        ("[emg]\ntau_act = inf\n", "emg.tau_act"),
        ("emg = 3\n", "[emg]"),
        ("effort = \n", "invalid TOML"),
    ):
        yield Case(cat, f"tac --user file {body.strip()!r}", (*TAC, "--user", "{tmp}/u.toml"),
                   (("u.toml", body),), names=names)  # fmt: skip


def all_cases() -> list[Case]:
    """Every case of the table (ids unique)."""
    cases = [*wrist_file_cases(), *tendon_cases(), *plant_twin_cases(), *campaign_cases(),
             *source_cases(), *identify_cases(), *export_cases(), *run_option_cases(),
             *tac_cases()]  # fmt: skip
    assert len({c.id for c in cases}) == len(cases)
    return cases


CASES = all_cases()


# ------------------------------------------------------------------------------- running


def _special(tmp: Path, assets: Path, case: Case) -> Case:
    """The case with its ``@cut`` / ``@crc`` files (a rendered frame cut short, or with a byte
    of its image data changed) written; the rest as :func:`test_bad_input.prepare` writes."""
    frame = (assets / "frames" / "f0.png").read_bytes()
    files = []
    for name, content in case.files:
        if content == "@cut":
            content = frame[: len(frame) // 2]
        elif content == "@crc":
            data = bytearray(frame)
            data[len(data) // 2] ^= 0xFF
            content = bytes(data)
        files.append((name, content))
    return Case(case.cls, case.id, case.argv, tuple(files), case.expect, case.names, case.dirs)


def run_case(case: Case, tmp: Path, assets: Path) -> str:
    """The verdict of one table case run in-process: "clean" or what went wrong."""
    return verdict(case, execute(_special(tmp, assets, case), tmp, assets))


@pytest.fixture(scope="module")
def assets(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_assets(tmp_path_factory.mktemp("assets"))


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input_catalog(case: Case, assets: Path, tmp_path: Path) -> None:
    o = execute(_special(tmp_path, assets, case), tmp_path, assets)
    assert verdict(case, o) == "clean", (o.status, o.err[-2000:], o.new_files)


def test_the_catalog_covers_every_category() -> None:
    counts = Counter(c.cls for c in CASES)
    assert set(counts) | {"signals"} == set(CATEGORIES)
    assert len(CASES) + len(SIGNALS) >= 150


# ------------------------------------------------------------------------------- signals


@dataclass(frozen=True)
class SignalCase:
    """A real signal sent to ``softwrist run`` once its log has ``rows`` rows (or, ``rows``
    None, once the report's timing table is out: the timing file is then a FIFO the test
    holds); the exit status and the line expected."""

    id: str
    sig: int
    status: int
    line: str
    rows: int | None = 40
    onboard: bool = False


SIGNALS = (
    SignalCase("SIGINT mid-run", signal.SIGINT, 130, "safe stop: interrupted (Ctrl-C)"),
    SignalCase("SIGTERM mid-run", signal.SIGTERM, 143, "safe stop: interrupted (SIGTERM)"),
    SignalCase("SIGHUP mid-run", signal.SIGHUP, 129, "safe stop: interrupted (SIGHUP)"),
    SignalCase("SIGINT in the report", signal.SIGINT, 130,
               "completed; interrupted (Ctrl-C) while the report", rows=None),
    SignalCase("SIGTERM in the report", signal.SIGTERM, 143,
               "completed; interrupted (SIGTERM) while the report", rows=None),
)  # fmt: skip


def run_signal(case: SignalCase, tmp: Path) -> str:
    """Run one signal case in a real process; its verdict ("clean" or what went wrong)."""
    log = tmp / "run.csv"
    if case.rows is None:
        os.mkfifo(log.with_suffix(".timing.json"))
    duration = "600" if case.rows is not None else "0.5"
    proc = subprocess.Popen(
        [sys.executable, "-m", "softwrist.cli.main", "run", "--virtual", "--fast",
         "--duration", duration, "--log", str(log)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )  # fmt: skip
    assert proc.stdout is not None
    try:
        if case.rows is None:
            if not proc.stdout.readline().startswith("timing:"):
                return "no report"
            proc.send_signal(case.sig)
            with log.with_suffix(".timing.json").open() as fh:
                json.loads(fh.read())
        else:
            deadline = time.monotonic() + 300
            while proc.poll() is None and time.monotonic() < deadline:
                if log.exists() and log.read_text().count("\n") >= case.rows + 2:
                    break
                time.sleep(0.05)
            proc.send_signal(case.sig)
        _, err = proc.communicate(timeout=300)
    except subprocess.TimeoutExpired:
        return "timed out"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    err = messages(err)
    if "Traceback" in err:
        return "traceback"
    if proc.returncode != case.status:
        return f"exit {proc.returncode}"
    if err.count("\n") != 1:
        return "not one line"
    return "clean" if case.line in err else "does not name the signal"


@pytest.mark.parametrize("case", SIGNALS, ids=[c.id for c in SIGNALS])
def test_signal_catalog(case: SignalCase, tmp_path: Path) -> None:
    assert run_signal(case, tmp_path) == "clean"


def report(root: Path) -> dict[str, Counter[str]]:
    """Run the whole catalog under ``root``; the verdicts counted per category."""
    import tempfile

    assets = make_assets(root / "assets")
    out: dict[str, Counter[str]] = {c: Counter() for c in CATEGORIES}
    for case in CASES:
        v = run_case(case, Path(tempfile.mkdtemp(dir=root)), assets)
        out[case.cls][v] += 1
        if v != "clean":
            print(f"  {v:24s} {case.id}", file=sys.stderr)
    for sc in SIGNALS:
        v = run_signal(sc, Path(tempfile.mkdtemp(dir=root)))
        out["signals"][v] += 1
        if v != "clean":
            print(f"  {v:24s} {sc.id}", file=sys.stderr)
    return out


def print_report(counts: dict[str, Any]) -> None:
    """The counts as a table: category, cases, clean, and what the others did."""
    print(f"| {'category':34s} | {'cases':>5s} | {'clean':>5s} | not clean |")
    print(f"|{'-' * 36}|{'-' * 7}|{'-' * 7}|-----------|")
    for cat, c in counts.items():
        bad = ", ".join(f"{k} {n}" for k, n in c.items() if k != "clean") or "-"
        print(f"| {cat:34s} | {sum(c.values()):5d} | {c['clean']:5d} | {bad} |")
    total = sum(sum(c.values()) for c in counts.values())
    clean = sum(c["clean"] for c in counts.values())
    print(f"| {'total':34s} | {total:5d} | {clean:5d} | |")
