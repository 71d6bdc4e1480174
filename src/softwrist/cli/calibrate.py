"""``softwrist calibrate``: the camera calibration and the camera-to-base transform, from images.

* ``calibrate board`` writes a printable chessboard or ChArUco board (PNG).
* ``calibrate camera`` finds the board in a folder of images and writes the intrinsics in the
  ``--calib`` format (OpenCV FileStorage YAML), with the camera's tone curve measured from the
  board's black/white edges (``tone_curve``, which the tracker undoes).
* ``calibrate base`` averages a fixed ArUco marker on the wrist base over a folder of images or a
  video and writes ``camera_T_base`` in the ``--base`` format.

See ``docs/calibration.md`` for how to print, hold and check the board.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from softwrist.cli.options import (
    PRINT_LENGTH,
    Number,
    add_calib_option,
    add_marker_length_option,
    check_output_file,
)
from softwrist.errors import ConfigError
from softwrist.hardware.calibration import (
    Board,
    IntrinsicsResult,
    board_image,
    calibrate_intrinsics,
    estimate_base,
    image_files,
    read_frames,
    save_transform,
)
from softwrist.hardware.camera_model import (
    RigidTransform,
    load_calibration,
    load_transform,
    save_calibration,
)

__all__ = ["parse_board_size", "parse_offset", "register"]

#: Reprojection RMS [px] above which a calibration is reported as suspect.
RMS_WARN_PX = 0.5
#: Image coverage below which the distortion is reported as poorly determined.
COVERAGE_WARN = 0.3


def parse_board_size(text: str) -> tuple[int, int]:
    """``"9x6"`` -> (9, 6): inner corners along a row and down a column, each 2..100."""
    parts = text.lower().split("x")
    if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
        raise argparse.ArgumentTypeError(f"{text!r} is not COLSxROWS, e.g. 9x6")
    cols, rows = (int(p) for p in parts)
    if not (2 <= cols <= 100 and 2 <= rows <= 100):
        raise argparse.ArgumentTypeError(f"{text!r}: each count must be in 2..100 inner corners")
    return cols, rows


def parse_offset(text: str) -> tuple[float, float, float]:
    """``"X,Y,Z"`` [m] -> three finite floats, each within 1 m."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) and abs(v) <= 1.0 for v in values):
        raise argparse.ArgumentTypeError(f"{text!r} is not X,Y,Z in m, each within 1 m")
    return values[0], values[1], values[2]


def _add_board_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--board",
        type=parse_board_size,
        required=True,
        metavar="COLSxROWS",
        help="inner corners (where four squares meet) along a row and down a "
        "column, e.g. 9x6 (a board of 10x7 squares)",
    )
    p.add_argument(
        "--square",
        type=PRINT_LENGTH,
        required=True,
        metavar="M",
        help="side of one square as printed [m], e.g. 0.025",
    )
    p.add_argument(
        "--charuco-marker",
        type=PRINT_LENGTH,
        default=None,
        metavar="M",
        help="a ChArUco board with ArUco markers of this side [m] in its white "
        "squares (default: a plain chessboard)",
    )
    p.add_argument(
        "--dictionary",
        default="DICT_5X5_100",
        help="ChArUco marker dictionary (default DICT_5X5_100)",
    )


def _board(args: argparse.Namespace) -> Board:
    cols, rows = args.board
    board = Board(cols, rows, args.square, args.charuco_marker or 0.0, args.dictionary)
    if board.is_charuco:
        board.charuco()  # checks the dictionary now, before any image is read
    return board


def register(subparsers: Any) -> None:
    """Add the ``calibrate`` subcommand (with ``board``, ``camera``, ``base``)."""
    parser = subparsers.add_parser(
        "calibrate",
        help="make a board, calibrate the camera, calibrate the base transform",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(
        dest="target", metavar="TARGET", required=True, parser_class=type(parser)
    )
    board = sub.add_parser("board", help="write a printable calibration board (PNG)")
    _add_board_arguments(board)
    board.add_argument(
        "--dpi",
        type=Number(int, 50, 2400),
        default=300,
        help="printer resolution [dots per inch], 50..2400 (default 300)",
    )
    board.add_argument("--out", type=Path, required=True, metavar="BOARD.png",
                       help="the board image to write (PNG)")  # fmt: skip
    board.set_defaults(func=run_board)

    cam = sub.add_parser("camera", help="camera intrinsics from images of the board")
    cam.add_argument(
        "--images",
        type=Path,
        required=True,
        metavar="DIR",
        help="folder of images of the board (png, jpg, bmp, tif)",
    )
    _add_board_arguments(cam)
    cam.add_argument(
        "--k3",
        action="store_true",
        help="also fit k3 (wide-angle lenses; needs many views to the corners; default: k3 = 0)",
    )
    cam.add_argument("--out", type=Path, required=True, metavar="CAM.yaml",
                     help="the calibration to write (OpenCV YAML), for --calib")  # fmt: skip
    cam.set_defaults(func=run_camera)

    base = sub.add_parser("base", help="camera_T_base from a fixed marker on the wrist base")
    base.add_argument(
        "--images",
        required=True,
        metavar="DIR|VIDEO",
        help="folder of images or a video file showing the base marker",
    )
    add_calib_option(base, required=True)
    base.add_argument(
        "--marker-id",
        type=Number(int, 0, 1023),
        required=True,
        metavar="N",
        help="id of the base marker in --dictionary, 0..1023 (required)",
    )
    add_marker_length_option(base, "base marker", "required", ("--marker-size",), required=True)
    base.add_argument(
        "--dictionary", default="DICT_4X4_50", help="marker dictionary (default DICT_4X4_50)"
    )
    where = base.add_mutually_exclusive_group()
    where.add_argument(
        "--marker-offset",
        type=parse_offset,
        default=(0.0, 0.0, 0.0),
        metavar="X,Y,Z",
        help="marker centre in the base frame [m], its axes "
        "parallel to the base axes (default 0,0,0)",
    )
    where.add_argument(
        "--marker-pose",
        type=Path,
        default=None,
        metavar="POSE.yaml",
        help="file with base_T_marker (4x4, m), for a marker at any angle (default: "
        "--marker-offset)",
    )
    base.add_argument("--out", type=Path, required=True, metavar="BASE.yaml",
                      help="camera_T_base to write (4x4 [m]), read back by --base")  # fmt: skip
    base.set_defaults(func=run_base)


def run_board(args: argparse.Namespace) -> int:
    """Write the board image; returns 0."""
    board = _board(args)
    check_output_file(args.out, "--out")
    square_px = round(args.square / 0.0254 * args.dpi)
    image = board_image(board, square_px)
    if not cv2.imwrite(str(args.out), image):
        raise ConfigError(f"--out {args.out}: OpenCV cannot write this image type")
    w, h = image.shape[1] * 25.4 / args.dpi, image.shape[0] * 25.4 / args.dpi
    kind = "ChArUco board" if board.is_charuco else "chessboard"
    print(
        f"{kind} {board.cols}x{board.rows} inner corners, {square_px} px squares: "
        f"{w:.0f} x {h:.0f} mm at {args.dpi} dpi (print at 100 %, then measure a square) "
        f"-> {args.out}"
    )
    return 0


def _report(res: IntrinsicsResult, out: Path) -> None:
    k, d = res.calibration.camera_matrix, res.calibration.dist_coeffs
    sfx, sfy, scx, scy = res.std_px
    n = len(res.used) + len(res.skipped)
    skipped = f" (not found in: {', '.join(p.name for p in res.skipped[:8])}" + (
        ", ...)" if len(res.skipped) > 8 else ")"
    )
    print(f"board found in {len(res.used)} of {n} images" + (skipped if res.skipped else ""))
    print(
        f"fx = {k[0, 0]:.2f} +- {sfx:.2f} px, fy = {k[1, 1]:.2f} +- {sfy:.2f} px, "
        f"cx = {k[0, 2]:.2f} +- {scx:.2f} px, cy = {k[1, 2]:.2f} +- {scy:.2f} px"
    )
    print("distortion k1 k2 p1 p2 k3 = " + " ".join(f"{v:.5f}" for v in d))
    worst = int(np.argmax(res.view_rms_px))
    print(
        f"reprojection RMS {res.rms_px:.3f} px (worst view {res.used[worst].name} "
        f"{res.view_rms_px[worst]:.3f} px); board outlines cover {res.coverage:.0%} of the "
        f"image -> {out}"
    )
    _report_tone(res)
    if res.rms_px > RMS_WARN_PX:
        print(
            f"warning: RMS above {RMS_WARN_PX} px: check the board is flat, the square size, "
            "and drop blurred views",
            file=sys.stderr,
        )
    if res.coverage < COVERAGE_WARN:
        print(
            f"warning: the board covered only {res.coverage:.0%} of the image: add views "
            "near the corners and edges so the distortion is determined",
            file=sys.stderr,
        )


def _report_tone(res: IntrinsicsResult) -> None:
    """The measured tone curve, and how far the other curves would move the board's edges."""
    fit = res.tone
    others = ", ".join(f"{name} {e:+.3f} px" for name, e in fit.offsets_px.items())
    if fit.determined:
        print(
            f"tone curve {fit.tone} (stored; the tracker undoes it): mean edge offset in "
            f"linear light {others} (+- {fit.std_px:.3f} px, {fit.edges} edges)"
        )
        return
    print(
        f"warning: the board's edges do not determine the tone curve ({fit.edges} edges"
        + (f"; {others}" if others else "")
        + "): none stored, the tracker assumes srgb; add sharper views, or track with --tone",
        file=sys.stderr,
    )


def run_camera(args: argparse.Namespace) -> int:
    """Calibrate the intrinsics and write them; returns 0."""
    board = _board(args)
    files = image_files(args.images)
    check_output_file(args.out, "--out")
    res = calibrate_intrinsics(files, board, fix_k3=not args.k3)
    save_calibration(args.out, res.calibration)
    _report(res, args.out)
    return 0


def run_base(args: argparse.Namespace) -> int:
    """Estimate camera_T_base and write it; returns 0."""
    calib = load_calibration(args.calib)
    if args.marker_pose is not None:
        base_T_marker = load_transform(args.marker_pose, "base_T_marker")
    else:
        m = np.eye(4)
        m[:3, 3] = args.marker_offset
        base_T_marker = RigidTransform(m)
    check_output_file(args.out, "--out")
    est, seen, total = estimate_base(
        read_frames(args.images),
        calib,
        args.dictionary,
        args.marker_id,
        args.marker_length,
        base_T_marker,
    )
    save_transform(args.out, est)
    t = est.translation
    print(
        f"base marker {args.dictionary} id {args.marker_id} found in {seen} of {total} frames; "
        f"base origin at ({t[0]:.4f}, {t[1]:.4f}, {t[2]:.4f}) m in the camera frame, "
        f"{np.linalg.norm(t):.3f} m away -> {args.out}"
    )
    return 0
