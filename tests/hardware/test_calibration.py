"""Camera and base calibration on synthetic views with known intrinsics and poses."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from softwrist.errors import ConfigError
from softwrist.hardware.calibration import (
    calibrate_intrinsics,
    estimate_base,
    image_files,
    save_transform,
)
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
PATTERN = (9, 6)
SQUARE = 0.02  # m
S = 4  # supersampling


def project(points_cam: np.ndarray) -> np.ndarray:
    p = points_cam @ K_TRUE.T
    return p[:, :2] / p[:, 2:]


def warp_plane(texture: np.ndarray, tex_px: np.ndarray, img_px: np.ndarray) -> np.ndarray:
    """Warp a planar texture so that its points tex_px land on img_px; 4x supersampled."""
    big = img_px * S + (S - 1) / 2
    h = cv2.getPerspectiveTransform(tex_px.astype(np.float32), big.astype(np.float32))
    canvas = cv2.warpPerspective(
        texture, h, (SIZE[0] * S, SIZE[1] * S), flags=cv2.INTER_LINEAR, borderValue=128
    )
    return cv2.resize(canvas, SIZE, interpolation=cv2.INTER_AREA)


def board_texture(px: int = 40) -> tuple[np.ndarray, float]:
    """Chessboard with a one-square white margin; returns it and the pixel of corner (0, 0)."""
    cols, rows = PATTERN[0] + 1, PATTERN[1] + 1
    img = np.full(((rows + 2) * px, (cols + 2) * px), 255, np.uint8)
    for j in range(rows):
        for i in range(cols):
            if (i + j) % 2 == 0:
                img[(j + 1) * px : (j + 2) * px, (i + 1) * px : (i + 2) * px] = 0
    return img, 2 * px - 0.5


def board_view(camera_T_board: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    tex, c0 = board_texture()
    px_per_m = 40 / SQUARE
    # four board points far apart: the margin corners, in metres and in texture pixels
    h, w = tex.shape
    tex_px = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [w - 0.5, h - 0.5], [-0.5, h - 0.5]])
    board_m = np.column_stack([(tex_px - c0) / px_per_m, np.zeros(4)])
    cam = (camera_T_board[:3, :3] @ board_m.T).T + camera_T_board[:3, 3]
    img = warp_plane(tex, tex_px, project(cam)).astype(float)
    img = cv2.GaussianBlur(img, (0, 0), 0.6) + rng.normal(0, 1.5, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def board_poses(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    centre = np.array([(PATTERN[0] - 1) * SQUARE / 2, (PATTERN[1] - 1) * SQUARE / 2, 0.0])
    poses = []
    for _ in range(n):
        az, el = rng.uniform(-math.pi, math.pi), math.radians(rng.uniform(45, 70))
        dist = rng.uniform(0.33, 0.45)
        eye = centre + dist * np.array(
            [math.cos(az) * math.cos(el), math.sin(az) * math.cos(el), math.sin(el)]
        )
        up = (math.cos(az + 1.3), math.sin(az + 1.3), 0.0)
        cam_T_board = look_at(eye, centre + rng.normal(0, 0.04, 3), up).matrix
        poses.append(cam_T_board)
    return poses


def write_board_views(folder: Path, rng: np.random.Generator, n: int = 16) -> None:
    folder.mkdir()
    for k, pose in enumerate(board_poses(rng, n)):
        cv2.imwrite(str(folder / f"view{k:02d}.png"), board_view(pose, rng))


def test_intrinsics_recovered_from_rendered_chessboards(tmp_path: Path) -> None:
    rng = np.random.default_rng(7)
    write_board_views(tmp_path / "views", rng)
    res = calibrate_intrinsics(image_files(tmp_path / "views"), PATTERN, SQUARE)
    k = res.calibration.camera_matrix
    assert len(res.used) >= 10
    assert res.rms_px < 0.3
    # stated tolerance: focal length within 1.5 %, principal point within 10 px. Measured on
    # these views: fx, fy +0.6 % and +0.8 %, cx -4.8 px, cy +0.8 px; the same poses' exact
    # corner projections recover K to 1e-6, so the bias comes from rendering plus detection.
    assert k[0, 0] == pytest.approx(K_TRUE[0, 0], rel=1.5e-2)
    assert k[1, 1] == pytest.approx(K_TRUE[1, 1], rel=1.5e-2)
    assert abs(k[0, 2] - K_TRUE[0, 2]) < 10.0 and abs(k[1, 2] - K_TRUE[1, 2]) < 10.0
    assert np.all(np.abs(res.calibration.dist_coeffs[:2]) < 0.05)
    out = tmp_path / "camera.yaml"
    save_calibration(out, res.calibration)
    np.testing.assert_allclose(load_calibration(out).camera_matrix, k)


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
    est, n = estimate_base(
        image_files(folder), calib, "DICT_4X4_50", 3, length, RigidTransform(base_T_marker)
    )
    assert n == 8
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
        calibrate_intrinsics(image_files(bad), PATTERN, SQUARE)
    blank = tmp_path / "blank"
    blank.mkdir()
    for k in range(3):
        cv2.imwrite(str(blank / f"{k}.png"), np.full((120, 160), 200, np.uint8))
    with pytest.raises(ConfigError, match="found in 0 of 3 images"):
        calibrate_intrinsics(image_files(blank), PATTERN, SQUARE)
    with pytest.raises(ConfigError, match="directory"):
        save_transform(tmp_path / "no" / "base.yaml", RigidTransform(np.eye(4)))
