"""``softwrist render``: synthetic camera frames of the tip marker at known (alpha, gamma).

With --alpha and --gamma: one frame. With --motion: a folder of frames (frame_00000.png ...) of
the wrist following the quintic move from straight to --target in the motion's plane over
--move-time, sampled at --fps for --duration, and poses.csv with the true t [s], alpha [rad],
gamma [rad] and file name of each frame.

Use it to check a setup: render with your calibration, base transform and marker files, then run
``softwrist track`` on the image or the folder (with the same --fps); it should return the angles
you rendered.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from softwrist.cli.options import (
    AZIMUTH,
    SEED,
    Angle,
    Number,
    check_output_dir,
    check_output_file,
)
from softwrist.cli.track import BaseMarkerSpec, add_setup_arguments, load_base, load_setup
from softwrist.control.reference import Reference
from softwrist.errors import ConfigError, DeviceError
from softwrist.hardware.camera_model import CameraCalibration, MarkerConfig, RigidTransform
from softwrist.hardware.render import RenderSettings, render_frame
from softwrist.hardware.tracking import TrackerConfig
from softwrist.simulation.scenarios import MOTIONS, PAPER_MOVE_TIME

#: Most frames one sequence may have (duration x fps): about 1 GB of 640 x 480 PNGs.
MAX_FRAMES = 10_000
#: The options of a sequence, which need --motion.
SEQUENCE_OPTIONS = ("target", "move_time", "duration", "fps")

__all__ = ["register", "run"]


def register(subparsers: Any) -> None:
    """Add the ``render`` subcommand to an argparse subparsers object."""
    parser = subparsers.add_parser(
        "render",
        help="render a synthetic camera frame of the tip marker at (alpha, gamma)",
        description=__doc__,
    )
    parser.add_argument(
        "--alpha",
        type=Angle(0.0, math.pi),
        default=None,
        metavar="ANGLE",
        help="one frame: bending angle, e.g. 35deg or 0.61rad (bare: rad), >= 0 "
        "(with --gamma; default: none, give --motion instead)",
    )
    parser.add_argument(
        "--gamma",
        type=AZIMUTH,
        default=None,
        metavar="ANGLE",
        help="one frame: bending-plane azimuth (bare: rad): 0 ulnar, 90deg flexion, "
        "180deg radial, 270deg extension (with --alpha; default: none)",
    )
    parser.add_argument(
        "--motion",
        choices=tuple(MOTIONS),
        default=None,
        help="a frame sequence of the move from straight to --target in this motion's plane "
        "(instead of --alpha/--gamma; --out is then a folder; default: none)",
    )
    parser.add_argument(
        "--target",
        type=Angle(0.0, math.pi),
        default=None,
        metavar="ANGLE",
        help="final bending angle of the move, >= 0 (bare: rad; default 35deg)",
    )
    parser.add_argument(
        "--move-time",
        type=Number(float, 0.0, 600.0, low_open=True, unit="s"),
        default=None,
        metavar="S",
        help=f"time of the quintic move [s], up to 600 (default {PAPER_MOVE_TIME:g})",
    )
    parser.add_argument(
        "--duration",
        type=Number(float, 0.0, 3600.0, unit="s"),
        default=None,
        metavar="S",
        help="length of the sequence [s], up to 3600 (default: the move time)",
    )
    parser.add_argument(
        "--fps",
        type=Number(float, 0.0, 1000.0, low_open=True, unit="Hz"),
        default=None,
        metavar="HZ",
        help="frame rate of the sequence [Hz]: frame k is at t = k / fps (default 30, "
        "as softwrist track)",
    )
    add_setup_arguments(parser, base_marker=False)
    parser.add_argument(
        "--blur",
        type=Number(float, 0.0, 50.0, unit="px"),
        default=0.0,
        metavar="PX",
        help="Gaussian blur standard deviation [px], up to 50 (default 0)",
    )
    parser.add_argument(
        "--noise",
        type=Number(float, 0.0, 255.0),
        default=0.0,
        metavar="LEVELS",
        help="Gaussian noise standard deviation [grey levels of 255], up to 255 (default 0)",
    )
    parser.add_argument("--seed", type=SEED, default=0, help="noise seed, 0..2^32-1 (default 0)")
    parser.add_argument(
        "--no-backbone", action="store_true", help="do not draw the backbone (default: drawn, 8 mm)"
    )
    parser.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="IMG.png|DIR",
        help="output image (format from the suffix, e.g. .png); with --motion, a folder for "
        "frame_00000.png ... and poses.csv",
    )
    parser.set_defaults(func=run)


def _check_mode(args: argparse.Namespace) -> None:
    """One frame (--alpha and --gamma) or one sequence (--motion), never both or neither."""
    given = [f"--{k.replace('_', '-')}" for k in SEQUENCE_OPTIONS if getattr(args, k) is not None]
    if args.motion is not None:
        if args.alpha is not None or args.gamma is not None:
            raise ConfigError("give either --alpha/--gamma (one frame) or --motion, not both")
        return
    if args.alpha is None or args.gamma is None:
        raise ConfigError("give --alpha and --gamma (one frame) or --motion (a sequence)")
    if given:
        verb = "needs" if len(given) == 1 else "need"
        raise ConfigError(f"{', '.join(given)} {verb} --motion (a sequence), not one frame")


def run(args: argparse.Namespace) -> int:
    """Render one frame to ``args.out``, or with ``args.motion`` a sequence; returns 0."""
    _check_mode(args)
    if args.motion is not None:
        return _run_sequence(args)
    alpha, gamma = args.alpha, args.gamma
    if not (math.isfinite(alpha) and math.isfinite(gamma)) or not 0 <= alpha <= math.pi:
        raise ConfigError(
            f"--alpha must be in [0, pi] rad and --gamma finite, got {alpha}, {gamma}"
        )
    check_output_file(args.out, "--out")
    if not cv2.haveImageWriter(str(args.out)):
        raise ConfigError(
            f"--out {args.out}: OpenCV has no writer for the suffix {args.out.suffix!r}"
        )
    calib, base, marker, length, settings = _setup(args)
    rng = np.random.default_rng(args.seed)
    image = render_frame(alpha, gamma, calib, base, marker, length, settings, rng)
    _write(args.out, image)
    print(
        f"softwrist render: alpha={alpha:.6g} rad gamma={gamma:.6g} rad -> {args.out}",
        file=sys.stderr,
    )
    return 0


def _setup(
    args: argparse.Namespace,
) -> tuple[CameraCalibration, RigidTransform, MarkerConfig, float, RenderSettings]:
    """Calibration, camera_T_base, marker, wrist length [m] and appearance from ``args``."""
    calib, marker = load_setup(args)
    length = TrackerConfig(length=args.length).length
    base = load_base(args.base)
    if isinstance(base, BaseMarkerSpec):
        raise ConfigError(f"{args.base}: render needs a camera_T_base transform, not a base marker")
    settings = RenderSettings(
        blur_sigma_px=args.blur,
        noise_std=args.noise,
        backbone_diameter=0.0 if args.no_backbone else 0.008,
    )
    return calib, base, marker, length, settings


def _write(path: Path, image: np.ndarray) -> None:
    """Write ``image`` to ``path``; DeviceError if OpenCV cannot."""
    try:
        ok = cv2.imwrite(str(path), image)
    except cv2.error:
        ok = False
    if not ok:
        raise DeviceError(f"cannot write image {path} (unknown suffix or not writable)")


def _run_sequence(args: argparse.Namespace) -> int:
    """Render the frames of the move to the folder ``args.out``, with poses.csv; returns 0."""
    target = math.radians(35.0) if args.target is None else args.target
    move_time = PAPER_MOVE_TIME if args.move_time is None else args.move_time
    duration = move_time if args.duration is None else args.duration
    fps = 30.0 if args.fps is None else args.fps
    # frame k at t = k / fps up to the end, included when the duration is a whole number of
    # periods (to 1e-9 of a period: 0.29 s at 100 Hz is 30 frames, not 29 from rounding)
    n = math.floor(duration * fps + 1e-9) + 1
    if n > MAX_FRAMES:
        raise ConfigError(
            f"--duration {duration:g} s at --fps {fps:g} Hz is {n} frames; at most {MAX_FRAMES}"
        )
    out: Path = args.out
    check_output_dir(out, "--out")
    if out.is_dir():
        old = sorted(p.name for p in out.iterdir() if p.name.startswith(("frame_", "poses.")))
        if old:
            raise ConfigError(
                f"--out {out} already holds {old[0]} (of an earlier sequence); "
                "give an empty or new folder"
            )
    calib, base, marker, length, settings = _setup(args)
    gamma = MOTIONS[args.motion]
    t = np.arange(n) / fps
    alpha, _ = Reference(kind="quintic", start=0.0, target=target, duration=move_time)(t)
    rng = np.random.default_rng(args.seed)
    out.mkdir(parents=True, exist_ok=True)
    # poses.csv is written row by row after each frame: a crash leaves the truth of every
    # frame on disk, and no row without its frame
    with (out / "poses.csv").open("w", newline="", buffering=1) as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(("frame", "t", "alpha", "gamma", "source"))
        for k, (tk, ak) in enumerate(zip(t, alpha, strict=True)):
            name = f"frame_{k:05d}.png"
            image = render_frame(float(ak), gamma, calib, base, marker, length, settings, rng)
            _write(out / name, image)
            writer.writerow((k, f"{tk:.9g}", f"{ak:.12g}", f"{gamma:.12g}", name))
    print(
        f"softwrist render: {args.motion} to {target:.6g} rad in {move_time:g} s, "
        f"{len(t)} frames at {fps:g} Hz -> {out}/ (truth in poses.csv)",
        file=sys.stderr,
    )
    return 0
