"""``softwrist calibrate board | camera | base`` end to end, on views drawn with known truth.

The views come from the drawing of ``tests/hardware/test_calibration.py`` (board images warped
with the true homography), loaded from that file so both tests draw the same way.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import io
import math
from pathlib import Path
from types import ModuleType

import cv2
import numpy as np
import pytest

from softwrist.cli import main as cli_main
from softwrist.cli.track import load_base
from softwrist.hardware.camera_model import (
    CameraCalibration,
    load_calibration,
    load_transform,
    look_at,
    save_calibration,
)


def _drawing() -> ModuleType:
    path = Path(__file__).parents[1] / "hardware" / "test_calibration.py"
    spec = importlib.util.spec_from_file_location("calibration_drawing", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


D = _drawing()


def softwrist(*argv: str) -> tuple[int, str, str]:
    """Run the command line in-process: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = cli_main.main(list(argv))
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 2
    return code, out.getvalue(), err.getvalue()


def test_board_prints_at_the_asked_size(tmp_path: Path) -> None:
    out = tmp_path / "board.png"
    code, text, _ = softwrist("calibrate", "board", "--board", "9x6", "--square", "0.025",
                              "--dpi", "300", "--out", str(out))  # fmt: skip
    assert code == 0 and "300 x 225 mm at 300 dpi" in text
    gray = cv2.imread(str(out), cv2.IMREAD_GRAYSCALE)
    ok, corners = cv2.findChessboardCornersSB(gray, (9, 6))
    assert ok
    c = corners.reshape(6, 9, 2)
    square_px = 0.025 / 0.0254 * 300  # 295.3 px, drawn as 295
    gaps = np.concatenate([np.linalg.norm(np.diff(c, axis=1), axis=-1).ravel(),
                           np.linalg.norm(np.diff(c, axis=0), axis=-1).ravel()])  # fmt: skip
    assert np.all(np.abs(gaps - square_px) < 0.6)


@pytest.mark.parametrize("charuco", [False, True], ids=["chessboard", "charuco"])
def test_camera_recovers_the_intrinsics(tmp_path: Path, charuco: bool) -> None:
    board = D.CHARUCO if charuco else D.CHESS
    views = tmp_path / "views"
    D.write_board_views(views, board, np.random.default_rng(5))
    cv2.imwrite(str(views / "zz_wall.png"), np.full((480, 640), 180, np.uint8))
    out = tmp_path / "cam.yaml"
    extra = ("--charuco-marker", "0.015") if charuco else ()
    code, text, err = softwrist("calibrate", "camera", "--images", str(views), "--board", "9x6",
                                "--square", "0.02", *extra, "--out", str(out))  # fmt: skip
    assert code == 0, err
    n = int(text.split("board found in ")[1].split()[0])
    assert (
        n >= 10 and f"found in {n} of 17 images (not found in: " in text and "zz_wall.png" in text
    )
    k = load_calibration(out).camera_matrix
    # tolerances of tests/hardware/test_calibration.py: f 0.3 %, principal point 2 px
    assert k[0, 0] == pytest.approx(610.0, rel=3e-3) and k[1, 1] == pytest.approx(610.0, rel=3e-3)
    assert abs(k[0, 2] - 322.0) < 2.0 and abs(k[1, 2] - 236.0) < 2.0
    assert "reprojection RMS 0.0" in text


def _marker_frames(n: int, rng: np.random.Generator) -> tuple[np.ndarray, list[np.ndarray]]:
    base_T_marker = np.eye(4)
    base_T_marker[:3, 3] = (0.0, -0.04, 0.0)
    camera_T_base = look_at((0.22, -0.25, 0.12), (0.0, -0.02, 0.02)).matrix
    frames = [D.marker_view(camera_T_base @ base_T_marker, 0.04, rng) for _ in range(n)]
    return camera_T_base, frames


def _pose_errors(truth: np.ndarray, est: np.ndarray) -> tuple[float, float]:
    """(rotation error [deg], translation error [m])."""
    err = np.linalg.inv(truth) @ est
    angle = math.degrees(math.acos(min(1.0, (np.trace(err[:3, :3]) - 1) / 2)))
    return angle, float(np.linalg.norm(est[:3, 3] - truth[:3, 3]))


def test_base_from_a_video(tmp_path: Path) -> None:
    camera_T_base, frames = _marker_frames(10, np.random.default_rng(11))
    video = tmp_path / "base.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"FFV1"), 10, (640, 480), False)
    assert writer.isOpened()
    for f in frames:
        writer.write(f)
    writer.release()
    cam = tmp_path / "cam.yaml"
    save_calibration(cam, CameraCalibration(D.K_TRUE, np.zeros(5), (640, 480)))
    out = tmp_path / "base.yaml"
    code, text, err = softwrist("calibrate", "base", "--images", str(video), "--calib", str(cam),
                                "--marker-id", "3", "--marker-length", "0.04",
                                "--marker-offset", "0,-0.04,0", "--out", str(out))  # fmt: skip
    assert code == 0, err
    assert "found in 10 of 10 frames" in text
    est = load_base(out)  # what `track --base` and `run --base` read
    assert not isinstance(est, tuple) and hasattr(est, "matrix")
    angle, dist = _pose_errors(camera_T_base, load_transform(out).matrix)
    # 0.5 deg and 1.5 % of the 0.35 m range: detected marker corners sit slightly inward, so
    # depth reads 0.5-3 % long (rig notes); the library test states the same tolerance
    assert angle < 0.5 and dist < 0.015 * np.linalg.norm(camera_T_base[:3, 3])


def test_base_from_a_folder_with_a_marker_pose_file(tmp_path: Path) -> None:
    camera_T_base, frames = _marker_frames(6, np.random.default_rng(12))
    folder = tmp_path / "frames"
    folder.mkdir()
    for i, f in enumerate(frames):
        cv2.imwrite(str(folder / f"f{i}.png"), f)
    cv2.imwrite(str(folder / "g_hand_in_front.png"), np.full((480, 640), 90, np.uint8))
    cam = tmp_path / "cam.yaml"
    save_calibration(cam, CameraCalibration(D.K_TRUE, np.zeros(5), (640, 480)))
    pose = tmp_path / "pose.yaml"
    fs = cv2.FileStorage(str(pose), cv2.FileStorage_WRITE)
    m = np.eye(4)
    m[:3, 3] = (0.0, -0.04, 0.0)
    fs.write("base_T_marker", m)
    fs.release()
    out = tmp_path / "base.yaml"
    code, text, err = softwrist("calibrate", "base", "--images", str(folder), "--calib", str(cam),
                                "--marker-id", "3", "--marker-length", "0.04",
                                "--marker-pose", str(pose), "--out", str(out))  # fmt: skip
    assert code == 0, err
    assert "found in 6 of 7 frames" in text
    angle, dist = _pose_errors(camera_T_base, load_transform(out).matrix)
    assert angle < 0.5 and dist < 0.015 * np.linalg.norm(camera_T_base[:3, 3])


# ------------------------------------------------------------------------------- bad input


def _nested_numeric_options() -> list[tuple[str, str]]:
    """(target, option) of every numeric option of the calibrate subcommands, from the parser
    (the generated suite of tests/cli/test_bad_input.py walks the top-level subcommands)."""
    parser = cli_main.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    nested = next(
        a for a in sub.choices["calibrate"]._actions if isinstance(a, argparse._SubParsersAction)
    )
    return [
        (name, a.option_strings[-1])
        for name, p in nested.choices.items()
        for a in p._actions
        if a.option_strings and getattr(a.type, "kind", a.type) in (int, float)
    ]


VALID_ARGV = {
    "board": ("--board", "9x6", "--square", "0.02", "--out", "{tmp}/b.png"),
    "camera": ("--images", "{tmp}", "--board", "9x6", "--square", "0.02", "--out", "{tmp}/c.yaml"),
    "base": ("--images", "{tmp}", "--calib", "{tmp}/cam.yaml", "--marker-id", "3",
             "--marker-length", "0.03", "--out", "{tmp}/b.yaml"),
}  # fmt: skip
NUMERIC = _nested_numeric_options()


def test_every_numeric_option_carries_its_range() -> None:
    assert {o for _, o in NUMERIC} >= {"--square", "--charuco-marker", "--marker-id", "--dpi"}
    parser = cli_main.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    nested = next(
        a for a in sub.choices["calibrate"]._actions if isinstance(a, argparse._SubParsersAction)
    )
    bare = [a for p in nested.choices.values() for a in p._actions if a.type in (int, float)]
    assert not bare


def _check_rejected(argv: list[str], tmp: Path, fragment: str) -> None:
    before = set(tmp.rglob("*"))
    code, _out, err = softwrist(*argv)
    assert code == 2, (argv, err)
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert fragment.lower() in err.lower(), err
    assert set(tmp.rglob("*")) == before, "files left behind"


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf", "-inf", "1e308"])
@pytest.mark.parametrize(("target", "option"), NUMERIC)
def test_numeric_sweep(target: str, option: str, value: str, tmp_path: Path) -> None:
    if (option, value) == ("--marker-id", "0"):
        return  # a valid id: covered by the runs above
    base = [a.replace("{tmp}", str(tmp_path)) for a in VALID_ARGV[target]]
    if option in base:
        i = base.index(option)
        del base[i : i + 2]
    _check_rejected(["calibrate", target, *base, f"{option}={value}"], tmp_path, option)


def _blank_images(folder: Path, n: int) -> None:
    folder.mkdir()
    for i in range(n):
        cv2.imwrite(str(folder / f"{i}.png"), np.full((120, 160), 200, np.uint8))


def test_bad_inputs_are_one_line_exit_2(tmp_path: Path) -> None:
    cam = ["calibrate", "camera", "--board", "9x6", "--square", "0.02"]
    out = str(tmp_path / "c.yaml")
    (tmp_path / "empty").mkdir()
    _check_rejected([*cam, "--images", str(tmp_path / "empty"), "--out", out], tmp_path,
                    "no images")  # fmt: skip
    _check_rejected([*cam, "--images", str(tmp_path / "nowhere"), "--out", out], tmp_path,
                    "not a folder of images")  # fmt: skip
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "a.png").write_bytes(b"not a png")
    _check_rejected([*cam, "--images", str(tmp_path / "junk"), "--out", out], tmp_path,
                    "a.png: cannot read as an image")  # fmt: skip
    _blank_images(tmp_path / "blank", 3)
    _check_rejected([*cam, "--images", str(tmp_path / "blank"), "--out", out], tmp_path,
                    "chessboard 9x6 found in 0 of 3 images; need >= 3")  # fmt: skip
    two = tmp_path / "two"
    two.mkdir()
    rng = np.random.default_rng(5)
    for i, pose in enumerate(D.board_poses(D.CHESS, rng, 3)[1:]):
        cv2.imwrite(str(two / f"{i}.png"), D.board_view(D.CHESS, pose, rng))
    _check_rejected([*cam, "--images", str(two), "--out", out], tmp_path,
                    "of 2 images; need >= 3")  # fmt: skip
    for path, fragment in (("/dev/full", "--out /dev/full"), (str(tmp_path / "x" / "c.yaml"),
                           "does not exist"), (str(tmp_path), "is a directory")):  # fmt: skip
        _check_rejected([*cam, "--images", str(two), "--out", path], tmp_path, fragment)
    for board, fragment in (("9", "COLSxROWS"), ("1x6", "2..100"), ("9x6x2", "COLSxROWS")):
        _check_rejected(["calibrate", "board", "--board", board, "--square", "0.02", "--out",
                         out], tmp_path, fragment)  # fmt: skip
    _check_rejected([*cam, "--images", str(two), "--charuco-marker", "0.03", "--out", out],
                    tmp_path, "smaller than the square")  # fmt: skip
    _check_rejected([*cam, "--images", str(two), "--charuco-marker", "0.01", "--dictionary",
                     "DICT_NOPE", "--out", out], tmp_path, "DICT_NOPE")  # fmt: skip


def test_base_bad_inputs(tmp_path: Path) -> None:
    cam = tmp_path / "cam.yaml"
    save_calibration(cam, CameraCalibration(D.K_TRUE, np.zeros(5), (640, 480)))
    _blank_images(tmp_path / "blank", 3)
    base = ["calibrate", "base", "--calib", str(cam), "--marker-id", "3", "--marker-length", "0.04"]
    out = str(tmp_path / "b.yaml")
    _check_rejected([*base, "--images", str(tmp_path / "blank"), "--out", out], tmp_path,
                    "base marker DICT_4X4_50 id 3 found in 0 of 3 images")  # fmt: skip
    _check_rejected([*base, "--images", str(tmp_path / "none.mp4"), "--out", out], tmp_path,
                    "neither a folder of images nor a video file")  # fmt: skip
    (tmp_path / "junk.mp4").write_bytes(b"\x00" * 64)
    _check_rejected([*base, "--images", str(tmp_path / "junk.mp4"), "--out", out], tmp_path,
                    "cannot open as a video")  # fmt: skip
    for offset in ("0,0", "a,b,c", "0,0,nan", "0,0,5"):
        _check_rejected([*base, "--images", str(tmp_path / "blank"), "--marker-offset", offset,
                         "--out", out], tmp_path, "--marker-offset")  # fmt: skip
    _check_rejected([*base, "--images", str(tmp_path / "blank"), "--marker-pose",
                     str(tmp_path / "nope.yaml"), "--out", out], tmp_path, "nope.yaml")  # fmt: skip
    _check_rejected(["calibrate", "base", "--calib", str(tmp_path / "nope.yaml"), "--marker-id",
                     "3", "--marker-length", "0.04", "--images", str(tmp_path / "blank"), "--out",
                     out], tmp_path, "nope.yaml")  # fmt: skip
