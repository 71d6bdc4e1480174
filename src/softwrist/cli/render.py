"""``softwrist render``: a synthetic camera frame of the tip marker at a known (alpha, gamma).

Use it to check a setup: render with your calibration, base transform and marker files, then run
``softwrist track`` on the image; it should return the angles you rendered.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from softwrist.cli.options import AZIMUTH, SEED, Angle, Number, check_output_file
from softwrist.cli.track import BaseMarkerSpec, add_setup_arguments, load_base, load_setup
from softwrist.errors import ConfigError, DeviceError
from softwrist.hardware.render import RenderSettings, render_frame
from softwrist.hardware.tracking import TrackerConfig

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
        required=True,
        metavar="ANGLE",
        help="bending angle, e.g. 35deg or 0.61rad (bare: rad), >= 0",
    )
    parser.add_argument(
        "--gamma",
        type=AZIMUTH,
        required=True,
        metavar="ANGLE",
        help="bending-plane azimuth (bare: rad): 0 ulnar, 90deg flexion, 180deg radial, "
        "270deg extension",
    )
    add_setup_arguments(parser)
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
    parser.add_argument("--no-backbone", action="store_true", help="do not draw the backbone")
    parser.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="IMG.png",
        help="output image (format from the suffix, e.g. .png)",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Render one frame to ``args.out``; returns 0."""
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
    rng = np.random.default_rng(args.seed)
    image = render_frame(alpha, gamma, calib, base, marker, length, settings, rng)
    try:
        ok = cv2.imwrite(str(args.out), image)
    except cv2.error:
        ok = False
    if not ok:
        raise DeviceError(f"cannot write image {args.out} (unknown suffix or not writable)")
    print(
        f"softwrist render: alpha={alpha:.6g} rad gamma={gamma:.6g} rad -> {args.out}",
        file=sys.stderr,
    )
    return 0
