"""softwrist track: bending angles per frame from a camera, a video or an image directory.

Writes one CSV row per frame, flushed line by line so no row is lost on a crash:
frame, t [s], detected (0/1), valid (0/1), alpha [rad], gamma [rad], reproj_px [px],
alpha_std [rad], gamma_std [rad] (the per-frame standard deviations from the fit), source
(the image file name for an image directory, else empty).
alpha and gamma are nan when the frame is not valid (never silently used); an image file of
a directory that cannot be read is such a frame (detected 0), counted at the end.

The base frame comes from --base: either a calibrated camera_T_base (or base_T_camera)
4x4 transform, or a fixed base marker (base_marker_id, base_marker_length [m],
base_T_marker 4x4), which is then averaged over the first --base-frames frames.
"""

from __future__ import annotations

import argparse
import csv
import itertools
import re
import sys
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from softwrist.cli.options import (
    Number,
    add_base_option,
    add_calib_option,
    add_marker_length_option,
    add_marker_option,
    check_output_file,
)
from softwrist.errors import ConfigError, DeviceError
from softwrist.hardware.aruco import BaseMarkerEstimator, detect_markers, make_detector
from softwrist.hardware.camera_model import (
    CameraCalibration,
    MarkerConfig,
    RigidTransform,
    default_base_path,
    default_camera_path,
    default_marker_path,
    load_calibration,
    load_marker_config,
    load_transform,
    read_config_file,
)
from softwrist.hardware.tracking import ArcTracker, TrackerConfig
from softwrist.hardware.video import ImageDirSource, open_source
from softwrist.model.params import check_range

__all__ = ["BaseMarkerSpec", "add_setup_arguments", "load_base", "load_setup", "register", "run"]

COLUMNS = (
    "frame",
    "t",
    "detected",
    "valid",
    "alpha",
    "gamma",
    "reproj_px",
    "alpha_std",
    "gamma_std",
    "source",
)


@dataclass(frozen=True)
class BaseMarkerSpec:
    """A fixed marker on the base: id, side length [m], pose in the base frame."""

    marker_id: int
    length: float
    base_T_marker: RigidTransform


def add_setup_arguments(parser: argparse.ArgumentParser, base_marker: bool = True) -> None:
    """Add --calib, --base, --marker, --marker-id, --marker-length and --length (``base_marker``:
    ``--base`` may be a base-marker spec; ``--camera`` is the deprecated spelling of --calib)."""
    add_calib_option(parser, ("--camera",))
    add_base_option(parser, marker_spec=base_marker)
    add_marker_option(parser)
    parser.add_argument(
        "--marker-id",
        type=Number(int, 0, 1023),
        default=None,
        metavar="N",
        help="override the tip marker id, 0 to the dictionary's size - 1 (default: the marker "
        "file's)",
    )
    add_marker_length_option(parser, "tip marker", "default: the --marker file's marker_length")
    parser.add_argument(
        "--length",
        type=Number(float, 0.0, 2.0, low_open=True, unit="m"),
        default=0.075,
        metavar="L",
        help="wrist section length [m], up to 2 (default 0.075)",
    )


def load_setup(args: argparse.Namespace) -> tuple[CameraCalibration, MarkerConfig]:
    """The calibration and marker config named by ``args`` (packaged defaults if None)."""
    calib = load_calibration(args.calib or default_camera_path())
    marker = load_marker_config(args.marker or default_marker_path())
    if args.marker_id is not None:
        marker = replace(marker, marker_id=args.marker_id)
    if args.marker_length is not None:
        marker = replace(marker, length=args.marker_length)
    return calib, marker


def load_base(path: Path | None) -> RigidTransform | BaseMarkerSpec:
    """A fixed camera_T_base, or the spec of a base marker to calibrate it from."""
    p = path or default_base_path()
    try:
        return load_transform(p, "camera_T_base")
    except ConfigError as exc:
        if "missing field" not in str(exc):
            raise
    try:
        m = load_transform(p, "base_T_marker")
    except ConfigError:
        raise ConfigError(f"{p}: needs camera_T_base, base_T_camera or base_T_marker") from None
    marker_id, length = _read_scalars(p, ("base_marker_id", "base_marker_length"))
    if (
        isinstance(marker_id, bool)
        or not isinstance(marker_id, int | float)
        or not (marker_id == int(marker_id) and 0 <= marker_id < 1024)
    ):
        raise ConfigError(f"{p}: base_marker_id = {marker_id!r} must be an integer in 0..1023")
    try:
        length = check_range("base_marker_length", length, 0.0, 1.0, low_open=True, unit="m")
    except ConfigError as exc:
        raise ConfigError(f"{p}: {exc}") from None
    return BaseMarkerSpec(int(marker_id), length, m)


def _read_scalars(path: Path, keys: tuple[str, ...]) -> list[Any]:
    data = read_config_file(path)
    missing = [k for k in keys if k not in data]
    if missing:
        raise ConfigError(f"{path}: missing field {missing[0]!r}")
    return [data[k] for k in keys]


Frames = Iterator[tuple[float, np.ndarray | None, str]]


def _frames(source: Any) -> Frames:
    """``(t, image, name)`` per frame; an image file that cannot be read is ``(t, None, name)``."""
    if isinstance(source, ImageDirSource):
        for i, f in enumerate(source.files):
            yield i / source.fps, source.read(i), f.name
    else:
        for t, image in source:
            yield t, image, ""


def _until_readable(frames: Frames, source: Any, spec: str) -> list[tuple[float, Any, str]]:
    """The frames up to the first readable image (nothing is written before it); ConfigError
    if the source ends without one (every file of a folder unreadable, an empty video)."""
    buffered = []
    for frame in frames:
        buffered.append(frame)
        if frame[1] is not None:
            return buffered
    if isinstance(source, ImageDirSource):
        raise ConfigError(f"--source {spec}: {source.summary()}")
    if not spec.isdigit():
        raise ConfigError(f"--source {spec}: the video has no frame")
    raise DeviceError(f"--source {spec}: the camera gave no frame")


def _calibrate_base(
    frames: Frames, spec: BaseMarkerSpec, calib: CameraCalibration, marker: MarkerConfig, n: int
) -> tuple[RigidTransform, list[tuple[float, np.ndarray | None, str]]]:
    """Average the base marker over the first n frames that show it; return them buffered."""
    detector = make_detector(marker.dictionary)
    estimator = BaseMarkerEstimator(calib, spec.length, spec.base_T_marker)
    buffered: list[tuple[float, np.ndarray | None, str]] = []
    for t, image, name in frames:
        buffered.append((t, image, name))
        if image is None:
            continue
        corners = detect_markers(detector, image).get(spec.marker_id)
        if corners is not None:
            estimator.add(corners)
        if estimator.count >= n:
            break
    if estimator.count < min(n, 3):
        raise DeviceError(f"base marker {spec.marker_id} seen in only {estimator.count} frames")
    return estimator.estimate(), buffered


def register(subparsers: Any) -> None:
    """Add the ``track`` subcommand to an argparse subparsers object."""
    parser = subparsers.add_parser(
        "track",
        help="estimate bending angles (alpha, gamma) per frame from a tip marker",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--source",
        required=True,
        metavar="SOURCE",
        help="camera index (e.g. 0), video file, or directory of images",
    )
    add_setup_arguments(parser)
    parser.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="POSES.csv",
        help="output CSV: frame, t [s], detected, valid, alpha [rad], gamma [rad], reproj_px "
        "[px], alpha_std [rad], gamma_std [rad], source",
    )
    parser.add_argument(
        "--max-reproj",
        type=Number(float, 0.0, 100.0, low_open=True, unit="px"),
        default=1.0,
        metavar="PX",
        help="reject frames whose RMS corner reprojection error exceeds this [px] (default 1)",
    )
    parser.add_argument(
        "--tone",
        choices=("srgb", "linear"),
        default=None,
        help="the camera's tone curve, undone before the marker edges are fitted "
        "(default: the curve calibrate camera measured and stored in the calibration, "
        "else srgb, as almost every 8-bit camera)",
    )
    parser.add_argument(
        "--fps",
        type=Number(float, 0.0, 1000.0, low_open=True, unit="Hz"),
        default=30.0,
        metavar="HZ",
        help="frame rate for the time stamps of an image directory [Hz] (default 30)",
    )
    parser.add_argument(
        "--base-frames",
        type=Number(int, 1, 1000),
        default=30,
        metavar="N",
        help="frames to average a base marker over, 1..1000 (base-marker spec only; default 30)",
    )
    parser.add_argument(
        "--max-frames",
        type=Number(int, 1, 10**9),
        default=None,
        metavar="N",
        help="stop after N frames (default: until the source ends)",
    )
    parser.set_defaults(func=run)


def _row(r: Any, name: str) -> list[str]:
    def num(x: float) -> str:
        return "nan" if not np.isfinite(x) else f"{x:.9g}"

    return [
        str(r.frame),
        num(r.t),
        str(int(r.detected)),
        str(int(r.valid)),
        num(r.alpha),
        num(r.gamma),
        num(r.reproj_px),
        num(r.alpha_std),
        num(r.gamma_std),
        name,
    ]


def run(args: argparse.Namespace) -> int:
    """Track every frame of ``args.source`` and write the CSV; returns 0."""
    calib, marker = load_setup(args)
    config = TrackerConfig(length=args.length, max_reproj_px=args.max_reproj, tone=args.tone)
    base = load_base(args.base)
    check_output_file(args.out, "--out")
    n_valid = n_frames = n_unreadable = 0
    refused: Counter[str] = Counter()
    try:
        source = open_source(str(args.source), fps=args.fps)
    except DeviceError as exc:
        if Path(args.source).is_file():  # a file OpenCV cannot decode: bad input
            raise ConfigError(f"--source {args.source}: not a video OpenCV can read") from exc
        if str(args.source).isdigit():  # a camera index that names no camera: bad input too
            raise ConfigError(f"--source {args.source}: {exc}") from None
        raise
    with source:
        frames: Frames = _frames(source)
        if args.max_frames is not None:
            frames = itertools.islice(frames, args.max_frames)
        frames = itertools.chain(_until_readable(frames, source, args.source), frames)
        buffered: list[tuple[float, np.ndarray | None, str]] = []
        if isinstance(base, BaseMarkerSpec):
            base, buffered = _calibrate_base(frames, base, calib, marker, args.base_frames)
        tracker = ArcTracker(calib, base, marker, config)
        with args.out.open("w", newline="", buffering=1) as fh:
            writer = csv.writer(fh, lineterminator="\n")
            writer.writerow(COLUMNS)
            for t, image, name in itertools.chain(buffered, frames):
                # an unreadable image is a frame without a detection, flagged, not the end
                result = (
                    tracker.update(image, t) if image is not None else tracker.estimate(None, t)
                )
                writer.writerow(_row(result, name))
                n_frames += 1
                n_valid += int(result.valid)
                n_unreadable += image is None
                if not result.valid and image is not None:
                    refused[refusal_kind(result.reason)] += 1
    bad = f", {n_unreadable} unreadable" if n_unreadable else ""
    print(
        f"softwrist track: {n_frames} frames, {n_valid} valid{bad} -> {args.out}", file=sys.stderr
    )
    if isinstance(source, ImageDirSource) and source.unreadable:
        print(f"softwrist track: {source.summary()}", file=sys.stderr)
    if refused:
        kinds = ", ".join(f"{n} {kind}" for kind, n in refused.most_common())
        print(f"softwrist track: refused: {kinds} (tone curve {tracker.tone})", file=sys.stderr)
    return 0


def refusal_kind(reason: str) -> str:
    """The kind of a refusal, its reason without the numbers ("alpha std 3.1e-03 rad > ..."
    -> "alpha std")."""
    return re.split(r" [-+]?[0-9]", reason, maxsplit=1)[0] or "refused"
