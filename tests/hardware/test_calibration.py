"""Camera and base calibration on synthetic views with known intrinsics and poses.

The views are drawn by warping a board image with the homography of the true projection
(4x supersampled, then area-averaged), blurred (sigma 0.6 px) and given grey-level noise
(sigma 1.5), so the true corner positions are the pinhole projections of the board corners.
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from softwrist.errors import ConfigError
from softwrist.hardware.calibration import (
    Board,
    board_image,
    calibrate_intrinsics,
    estimate_base,
    image_files,
    read_frames,
    refine_corners,
    save_transform,
)
from softwrist.hardware.camera_effects import encode_tone
from softwrist.hardware.camera_model import (
    CameraCalibration,
    RigidTransform,
    load_calibration,
    load_transform,
    look_at,
    save_calibration,
)

SIZE = (640, 480)
K_TRUE = np.array([[610.0, 0.0, 322.0], [0.0, 610.0, 236.0], [0.0, 0.0, 1.0]])
CHESS = Board(9, 6, 0.02)
CHARUCO = Board(9, 6, 0.02, marker=0.015)
S = 4  # supersampling
PX = 40  # board image pixels per square


def project(points_cam: np.ndarray) -> np.ndarray:
    p = points_cam @ K_TRUE.T
    return p[:, :2] / p[:, 2:]


def warp_plane(texture: np.ndarray, tex_px: np.ndarray, img_px: np.ndarray) -> np.ndarray:
    """Warp a planar texture so that its points tex_px land on img_px; 4x supersampled.

    Pixel centres are at integers at both resolutions, so low-resolution pixel u is the mean of
    high-resolution pixels S u .. S u + S - 1, centred at S u + (S - 1) / 2.
    """
    big = img_px * S + (S - 1) / 2
    h = cv2.getPerspectiveTransform(tex_px.astype(np.float32), big.astype(np.float32))
    canvas = cv2.warpPerspective(
        texture, h, (SIZE[0] * S, SIZE[1] * S), flags=cv2.INTER_LINEAR, borderValue=128
    )
    return cv2.resize(canvas, SIZE, interpolation=cv2.INTER_AREA)


def board_view(
    board: Board,
    camera_T_board: np.ndarray,
    rng: np.random.Generator,
    tone: str | None = None,
    blur: float = 0.6,
) -> np.ndarray:
    """A camera image of ``board``; inner corner (0, 0) is the board origin. With ``tone``: the
    board in linear light between reflectances 0.05 and 0.9, blurred, encoded with that curve
    (:func:`~softwrist.hardware.camera_effects.encode_tone`), then the noise and 8 bits."""
    tex = board_image(board, PX)
    h, w = tex.shape
    tex_px = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [w - 0.5, h - 0.5], [-0.5, h - 0.5]])
    board_m = np.column_stack([(tex_px - (2 * PX - 0.5)) * board.square / PX, np.zeros(4)])
    cam = board_m @ camera_T_board[:3, :3].T + camera_T_board[:3, 3]
    img = warp_plane(tex, tex_px, project(cam)).astype(float)
    if tone is not None:
        lin = 0.05 + 0.85 * img / 255.0
        lin = cv2.GaussianBlur(lin, (0, 0), blur) if blur > 0 else lin
        img = 255.0 * encode_tone(lin, tone) + rng.normal(0, 1.5, img.shape)
        return np.clip(np.round(img), 0, 255).astype(np.uint8)
    img = cv2.GaussianBlur(img, (0, 0), blur) + rng.normal(0, 1.5, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def board_poses(board: Board, rng: np.random.Generator, n: int) -> list[np.ndarray]:
    """camera_T_board of n views of the printed face (board -z side), tilted 20-45 deg, at
    0.33-0.45 m, rolled at random, aimed within about 4 cm of the board centre."""
    centre = np.array([(board.cols - 1) * board.square / 2, (board.rows - 1) * board.square / 2, 0])
    poses = []
    for _ in range(n):
        az, el = rng.uniform(-math.pi, math.pi), math.radians(rng.uniform(45, 70))
        dist = rng.uniform(0.33, 0.45)
        eye = centre + dist * np.array(
            [math.cos(az) * math.cos(el), math.sin(az) * math.cos(el), -math.sin(el)]
        )
        up = (math.cos(az + 1.3), math.sin(az + 1.3), 0.0)
        poses.append(look_at(eye, centre + rng.normal(0, 0.04, 3), up).matrix)
    return poses


def write_board_views(folder: Path, board: Board, rng: np.random.Generator, n: int = 16) -> None:
    folder.mkdir()
    for k, pose in enumerate(board_poses(board, rng, n)):
        cv2.imwrite(str(folder / f"view{k:02d}.png"), board_view(board, pose, rng))


def test_refined_chessboard_corners_sit_on_the_true_projections() -> None:
    """cornerSubPix on the chessboard detector's corners: every corner of every view within
    0.1 px of the pinhole projection (the detector alone is off by up to 0.44 px at 45-50 deg)."""
    rng = np.random.default_rng(7)
    obj = CHESS.object_points()
    worst = []
    for pose in board_poses(CHESS, rng, 8):
        gray = board_view(CHESS, pose, rng)
        ok, raw = cv2.findChessboardCornersSB(gray, (9, 6), flags=cv2.CALIB_CB_ACCURACY)
        if not ok:
            continue
        truth = project(obj @ pose[:3, :3].T + pose[:3, 3])
        got = refine_corners(gray, raw)
        # the detector may start from any corner: match each true corner to its nearest
        nearest = np.argmin(((truth[:, None] - got[None]) ** 2).sum(-1), axis=1)
        assert sorted(nearest) == list(range(len(obj)))
        worst.append(float(np.abs(got[nearest] - truth).max()))
    assert len(worst) >= 6
    assert max(worst) < 0.1, worst


def test_intrinsics_recovered_from_rendered_chessboards(tmp_path: Path) -> None:
    """Tolerance: fx, fy within 0.3 % (1.8 px), cx, cy within 2 px, |k1|, |k2| < 0.02.

    Over six seeds of these 16 drawn views (chessboard and ChArUco) the errors were at most
    0.9 px in f and cx, 0.5 px in cy, |k1|, |k2| <= 0.007: within 1.4 of the standard
    deviations OpenCV reports (0.3-0.6 px). Without the sub-pixel refinement the same kind
    of views gave fx, fy +0.6..+1.6 % and cx -2..-8.5 px, 4-10 standard deviations.
    """
    rng = np.random.default_rng(7)
    write_board_views(tmp_path / "views", CHESS, rng)
    res = calibrate_intrinsics(image_files(tmp_path / "views"), CHESS)
    k = res.calibration.camera_matrix
    assert len(res.used) >= 10 and len(res.used) + len(res.skipped) == 16
    assert res.rms_px < 0.06 and max(res.view_rms_px) < 0.1
    assert k[0, 0] == pytest.approx(K_TRUE[0, 0], rel=3e-3)
    assert k[1, 1] == pytest.approx(K_TRUE[1, 1], rel=3e-3)
    assert abs(k[0, 2] - K_TRUE[0, 2]) < 2.0 and abs(k[1, 2] - K_TRUE[1, 2]) < 2.0
    assert np.all(np.abs(res.calibration.dist_coeffs[:2]) < 0.02)
    assert all(0 < s < 1.0 for s in res.std_px)
    assert 0.3 < res.coverage < 1.0
    out = tmp_path / "camera.yaml"
    save_calibration(out, res.calibration)
    np.testing.assert_allclose(load_calibration(out).camera_matrix, k)


def test_intrinsics_recovered_from_rendered_charuco_boards(tmp_path: Path) -> None:
    """A ChArUco board of the same geometry, seen in the same kind of views: same tolerances."""
    rng = np.random.default_rng(3)
    write_board_views(tmp_path / "views", CHARUCO, rng)
    res = calibrate_intrinsics(image_files(tmp_path / "views"), CHARUCO)
    k = res.calibration.camera_matrix
    assert len(res.used) >= 12
    assert res.rms_px < 0.08
    assert k[0, 0] == pytest.approx(K_TRUE[0, 0], rel=3e-3)
    assert k[1, 1] == pytest.approx(K_TRUE[1, 1], rel=3e-3)
    assert abs(k[0, 2] - K_TRUE[0, 2]) < 2.0 and abs(k[1, 2] - K_TRUE[1, 2]) < 2.0
    assert np.all(np.abs(res.calibration.dist_coeffs[:2]) < 0.02)


def marker_view(camera_T_marker: np.ndarray, length: float, rng: np.random.Generator) -> np.ndarray:
    d = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    cell = 40
    side = 6 * cell
    tex = cv2.copyMakeBorder(
        cv2.aruco.generateImageMarker(d, 3, side, None, 1), cell, cell, cell, cell,
        cv2.BORDER_CONSTANT, value=255,
    )  # fmt: skip
    # marker corners TL, TR, BR, BL in the marker frame and in texture pixels
    half = length / 2
    obj = np.array([[-half, half, 0], [half, half, 0], [half, -half, 0], [-half, -half, 0]])
    tex_px = np.array([[cell - 0.5, cell - 0.5], [cell + side - 0.5, cell - 0.5],
                       [cell + side - 0.5, cell + side - 0.5], [cell - 0.5, cell + side - 0.5]])  # fmt: skip
    cam = (camera_T_marker[:3, :3] @ obj.T).T + camera_T_marker[:3, 3]
    img = warp_plane(tex, tex_px, project(cam)).astype(float) + rng.normal(
        0, 1.5, (SIZE[1], SIZE[0])
    )
    return np.clip(img, 0, 255).astype(np.uint8)


def test_base_transform_recovered_from_a_fixed_marker(tmp_path: Path) -> None:
    rng = np.random.default_rng(11)
    length = 0.04
    base_T_marker = np.eye(4)
    base_T_marker[:3, 3] = (0.0, -0.04, 0.0)  # on the base plate, beside the wrist
    camera_T_base = look_at((0.22, -0.25, 0.12), (0.0, -0.02, 0.02)).matrix
    folder = tmp_path / "base"
    folder.mkdir()
    for k in range(8):
        cv2.imwrite(
            str(folder / f"f{k}.png"), marker_view(camera_T_base @ base_T_marker, length, rng)
        )
    calib = CameraCalibration(K_TRUE, np.zeros(5), SIZE)
    est, n, total = estimate_base(
        read_frames(folder), calib, "DICT_4X4_50", 3, length, RigidTransform(base_T_marker)
    )
    assert n == total == 8
    err = np.linalg.inv(camera_T_base) @ est.matrix
    angle = math.acos(min(1.0, (np.trace(err[:3, :3]) - 1) / 2))
    # stated tolerance: 0.5 deg, and 1.5 % of the 0.35 m distance (detected marker corners sit
    # slightly inward, so depth reads 0.5-3 % long, as the rig notes measured)
    assert math.degrees(angle) < 0.5
    dist = np.linalg.norm(camera_T_base[:3, 3])
    assert np.linalg.norm(est.matrix[:3, 3] - camera_T_base[:3, 3]) < 0.015 * dist
    save_transform(tmp_path / "base.yaml", est)
    np.testing.assert_allclose(load_transform(tmp_path / "base.yaml").matrix, est.matrix)


def test_bad_inputs_are_config_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="not a folder"):
        image_files(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ConfigError, match="no images"):
        image_files(tmp_path / "empty")
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "a.png").write_bytes(b"not a png")
    with pytest.raises(ConfigError, match="cannot read as an image"):
        calibrate_intrinsics(image_files(bad), CHESS)
    blank = tmp_path / "blank"
    blank.mkdir()
    for k in range(3):
        cv2.imwrite(str(blank / f"{k}.png"), np.full((120, 160), 200, np.uint8))
    with pytest.raises(ConfigError, match="chessboard 9x6 found in 0 of 3 images; need >= 3"):
        calibrate_intrinsics(image_files(blank), CHESS)
    with pytest.raises(ConfigError, match="ChArUco board 9x6 found in 0 of 3 images"):
        calibrate_intrinsics(image_files(blank), CHARUCO)
    with pytest.raises(ConfigError, match="base marker DICT_4X4_50 id 3 found in 0 of 3"):
        estimate_base(read_frames(blank), CameraCalibration(K_TRUE, np.zeros(5), SIZE),
                      "DICT_4X4_50", 3, 0.03, RigidTransform())  # fmt: skip
    with pytest.raises(ConfigError, match="neither a folder of images nor a video"):
        next(read_frames(tmp_path / "missing.mp4"))
    (tmp_path / "junk.mp4").write_bytes(b"not a video")
    with pytest.raises(ConfigError, match="cannot open as a video"):
        next(read_frames(tmp_path / "junk.mp4"))
    with pytest.raises(ConfigError, match="smaller than the square"):
        Board(9, 6, 0.02, marker=0.02)
    with pytest.raises(ConfigError, match="need >= 2x2"):
        Board(1, 6, 0.02)
    with pytest.raises(ConfigError, match="DICT_4X4_50 has 50 markers; a 15x10 ChArUco"):
        Board(15, 10, 0.02, marker=0.015, dictionary="DICT_4X4_50").charuco()
    with pytest.raises(ConfigError, match="directory"):
        save_transform(tmp_path / "no" / "base.yaml", RigidTransform(np.eye(4)))
