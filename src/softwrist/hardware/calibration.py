"""Camera and base calibration from images (OpenCV), in the formats the rig reads.

* Intrinsics: a calibration :class:`Board` (a chessboard, or a ChArUco board whose white
  squares hold ArUco markers) seen from several poses. Chessboard corners are found with
  ``cv2.findChessboardCornersSB``, ChArUco corners with ``cv2.aruco.CharucoDetector``; both are
  then refined with ``cv2.cornerSubPix`` (:func:`refine_corners`) and fed to
  ``cv2.calibrateCameraExtended``. The camera's tone curve is measured from the same views'
  black/white edges (:mod:`~softwrist.hardware.tone_fit`) and stored with the intrinsics.
  Written with :func:`~softwrist.hardware.camera_model.save_calibration` (the ``--calib``
  format).
* Base transform: a fixed ArUco marker at a known pose ``base_T_marker`` in the wrist base frame,
  detected in every frame and averaged by
  :class:`~softwrist.hardware.aruco.BaseMarkerEstimator`. Written as ``camera_T_base`` (the
  ``--base`` format, :func:`~softwrist.hardware.camera_model.load_transform`).

Why the sub-pixel refinement: on views tilted by 45-50 deg the corners of
``findChessboardCornersSB`` (with ``CALIB_CB_ACCURACY``) are off by up to 0.44 px (RMS
0.08-0.14 px per view) in a pattern that is smooth over the board, so it does not average out:
16 such views gave fx, fy 0.6-1.6 % high and cx 2-8.5 px off. ``cornerSubPix`` on the same
corners leaves 0.02-0.04 px RMS and fx, fy within 0.2 %, cx, cy within about 1 px (within
two to three of the standard deviations ``calibrateCameraExtended`` reports).

Every user error (no images, unreadable file, no board found, too few views, unwritable output)
is a one-line :class:`~softwrist.errors.ConfigError`.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from softwrist.errors import ConfigError, DeviceError, SolverError
from softwrist.hardware.aruco import BaseMarkerEstimator, detect_markers, make_detector, to_gray
from softwrist.hardware.camera_model import CameraCalibration, RigidTransform
from softwrist.hardware.image_files import image_problem, read_image
from softwrist.hardware.tone_fit import EdgeSamples, ToneFit, board_edge_samples, fit_tone
from softwrist.hardware.video import VideoFileSource

__all__ = [
    "IMAGE_SUFFIXES",
    "MIN_VIEWS",
    "Board",
    "IntrinsicsResult",
    "board_image",
    "calibrate_intrinsics",
    "estimate_base",
    "image_files",
    "read_frames",
    "read_gray",
    "refine_corners",
    "save_transform",
]

FloatArray = NDArray[np.float64]
GrayImage = NDArray[np.uint8]

#: Image file suffixes read from a folder (lower case).
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")

#: Fewest board views accepted for an intrinsic calibration.
MIN_VIEWS = 3

#: Fewest ChArUco corners a view must show to be used (a homography needs 4; margin for noise).
MIN_CHARUCO_CORNERS = 8

_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4)


def image_files(folder: str | Path) -> list[Path]:
    """The image files of ``folder``, sorted by name; ConfigError if there are none."""
    p = Path(folder)
    if not p.is_dir():
        raise ConfigError(f"{p}: not a folder of images")
    files = sorted(f for f in p.iterdir() if f.is_file() and f.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise ConfigError(f"{p}: no images ({', '.join(IMAGE_SUFFIXES)})")
    return files


def read_gray(path: Path) -> GrayImage:
    """A grey image; ConfigError if the file cannot be decoded or claims a huge size
    (:func:`~softwrist.hardware.image_files.read_image`)."""
    img = read_image(path, cv2.IMREAD_GRAYSCALE)
    if img is None:
        why = image_problem(path) or "cannot be decoded"
        raise ConfigError(f"{path}: cannot read as an image: {why}")
    return img


def read_frames(source: str | Path) -> Iterator[GrayImage]:
    """Grey frames of a folder of images (sorted by name) or of a video file.

    Raises
    ------
    ConfigError
        If the source is neither, has no images, or a file or the video cannot be decoded.
    """
    p = Path(source)
    if p.is_dir():
        for f in image_files(p):
            yield read_gray(f)
        return
    if not p.is_file():
        raise ConfigError(f"{p}: neither a folder of images nor a video file")
    try:
        video = VideoFileSource(p)
    except DeviceError:
        raise ConfigError(f"{p}: cannot open as a video") from None
    with video:
        for _, image in video:
            yield to_gray(image)


@dataclass(frozen=True)
class Board:
    """A planar calibration target.

    Parameters
    ----------
    cols, rows : int
        Inner corners (where four squares meet) along a row and down a column, each >= 2; the
        board has ``(cols + 1) x (rows + 1)`` squares.
    square : float
        Side of one square [m] (> 0).
    marker : float
        Side of the ArUco markers of a ChArUco board [m], in (0, square); 0 for a chessboard.
    dictionary : str
        cv2.aruco predefined dictionary of a ChArUco board's markers.
    """

    cols: int
    rows: int
    square: float
    marker: float = 0.0
    dictionary: str = "DICT_5X5_100"

    def __post_init__(self) -> None:
        if min(self.cols, self.rows) < 2:
            raise ConfigError(f"board {self.cols}x{self.rows}: need >= 2x2 inner corners")
        if not self.square > 0:
            raise ConfigError(f"board square = {self.square:g} m must be > 0")
        if self.marker and not 0 < self.marker < self.square:
            raise ConfigError(
                f"ChArUco marker = {self.marker:g} m must be smaller than the square "
                f"{self.square:g} m"
            )

    @property
    def is_charuco(self) -> bool:
        """True for a ChArUco board."""
        return self.marker > 0

    @property
    def subpix_reach(self) -> float:
        """Half window of :func:`refine_corners` as a fraction of the square seen in the image:
        0.3 on a chessboard; on a ChArUco board 0.6 of the white gap between a square's corner
        and its marker, ``(square - marker) / (2 square)``, so the window sees no marker edge."""
        return 0.3 if not self.is_charuco else min(0.3, 0.6 * self.clear)

    @property
    def clear(self) -> float:
        """Depth of plain square on either side of an edge between two corners, as a fraction
        of the side: 0.5 on a chessboard, the white gap ``(square - marker) / (2 square)``
        around a ChArUco board's markers."""
        return 0.5 if not self.is_charuco else (self.square - self.marker) / (2 * self.square)

    def object_points(self) -> FloatArray:
        """Inner-corner coordinates on the board [m], shape (cols * rows, 3), z = 0, row by row
        (x along a row); the ChArUco corner ids follow the same order."""
        grid = np.mgrid[0 : self.cols, 0 : self.rows].T.reshape(-1, 2) * self.square
        return np.column_stack([grid, np.zeros(len(grid))]).astype(np.float64)

    def charuco(self) -> cv2.aruco.CharucoBoard:
        """The OpenCV ChArUco board (squares ``(cols + 1) x (rows + 1)``)."""
        code = (
            getattr(cv2.aruco, self.dictionary, None)
            if self.dictionary.startswith("DICT_")
            else None
        )
        if not isinstance(code, int):
            raise ConfigError(
                f"marker dictionary {self.dictionary!r} is not a cv2.aruco DICT_* name"
            )
        d = cv2.aruco.getPredefinedDictionary(code)
        need = (self.cols + 1) * (self.rows + 1) // 2
        if d.bytesList.shape[0] < need:
            raise ConfigError(
                f"{self.dictionary} has {d.bytesList.shape[0]} markers; a {self.cols}x{self.rows} "
                f"ChArUco board needs {need}"
            )
        return cv2.aruco.CharucoBoard((self.cols + 1, self.rows + 1), self.square, self.marker, d)


def board_image(board: Board, square_px: int) -> GrayImage:
    """A printable image of ``board``: squares of ``square_px`` pixels, top-left square black,
    and a white margin of one square all round (the chessboard detector needs it).

    Inner corner (i, j) lies at pixel ``((i + 2) * square_px - 0.5, (j + 2) * square_px - 0.5)``
    (pixel centres at integers). Print at ``square_px / square`` pixels per metre.
    """
    if not 8 <= square_px <= 2000:
        raise ConfigError(f"board square = {square_px} px must be in 8..2000")
    nx, ny = board.cols + 1, board.rows + 1
    cells = (np.add.outer(np.arange(ny), np.arange(nx)) % 2).astype(np.uint8) * 255
    inner = np.kron(cells, np.ones((square_px, square_px), np.uint8))
    if board.is_charuco:  # drawn here: CharucoBoard.generateImage fails for some sizes
        cb = board.charuco()
        side = round(board.marker / board.square * square_px)
        for marker_id, corners in zip(np.ravel(cb.getIds()), cb.getObjPoints(), strict=True):
            centre = np.asarray(corners).reshape(4, 3)[:, :2].mean(0) / board.square * square_px
            x, y = (round(float(v) - side / 2) for v in centre)
            marker = cv2.aruco.generateImageMarker(cb.getDictionary(), int(marker_id), side)
            inner[y : y + side, x : x + side] = marker
    m = square_px
    return np.asarray(
        cv2.copyMakeBorder(inner, m, m, m, m, cv2.BORDER_CONSTANT, value=255), dtype=np.uint8
    )


def refine_corners(gray: GrayImage, corners: ArrayLike, reach: float = 0.3) -> FloatArray:
    """Sub-pixel corners by ``cv2.cornerSubPix``, the window sized from the corner spacing.

    Parameters
    ----------
    gray : ndarray, shape (h, w), uint8
        The image.
    corners : ndarray, shape (n, 2)
        Initial corners [px], n >= 2.
    reach : float
        Half window as a fraction of the smallest corner spacing: 0.3 for a chessboard (no
        window reaches a neighbouring corner); for a ChArUco board
        :attr:`Board.subpix_reach`, so that no window reaches a marker.

    Returns
    -------
    ndarray, shape (n, 2)
        Refined corners [px]. The half window is ``reach`` x the smallest corner spacing,
        clipped to 2-10 px.
    """
    c = np.asarray(corners, dtype=np.float32).reshape(-1, 2)
    gaps = np.linalg.norm(c[:, None, :] - c[None, :, :], axis=-1)
    np.fill_diagonal(gaps, np.inf)
    win = int(np.clip(reach * float(gaps.min()), 2, 10))
    out = cv2.cornerSubPix(gray, c.reshape(-1, 1, 2).copy(), (win, win), (-1, -1), _SUBPIX_CRITERIA)
    return np.asarray(out, dtype=np.float64).reshape(-1, 2)


def _detect(
    gray: GrayImage, board: Board, detector: cv2.aruco.CharucoDetector | None
) -> tuple[FloatArray, FloatArray] | None:
    """Board points [m] (n, 3) and their refined image points [px] (n, 2), or None."""
    if detector is None:
        ok, corners = cv2.findChessboardCornersSB(
            gray, (board.cols, board.rows), flags=cv2.CALIB_CB_ACCURACY
        )
        if not ok:
            return None
        return board.object_points(), refine_corners(gray, corners, board.subpix_reach)
    corners, ids, _, _ = detector.detectBoard(gray)
    if ids is None or len(ids) < MIN_CHARUCO_CORNERS:
        return None
    obj = board.object_points()[np.asarray(ids, dtype=np.intp).ravel()]
    if np.linalg.svd(obj[:, :2] - obj[:, :2].mean(0), compute_uv=False)[1] < 0.5 * board.square:
        return None  # the corners seen lie on one line: no homography
    return obj, refine_corners(gray, corners, board.subpix_reach)


@dataclass(frozen=True)
class IntrinsicsResult:
    """Outcome of :func:`calibrate_intrinsics`.

    Attributes
    ----------
    calibration : CameraCalibration
        Camera matrix [px], distortion (k1 k2 p1 p2 k3), image size.
    rms_px : float
        RMS reprojection error over all used corners [px].
    std_px : tuple of float
        Standard deviations of fx, fy, cx, cy [px] that OpenCV estimates from the residuals.
    view_rms_px : tuple of float
        RMS reprojection error of each used view [px], in the order of ``used``.
    coverage : float
        Fraction of the image inside at least one view's board outline, in [0, 1].
    used, skipped : tuple of Path
        Images whose board was found, and those where it was not.
    tone : ToneFit
        The tone curve measured from the board's edges (:mod:`~softwrist.hardware.tone_fit`);
        ``calibration.tone`` is its curve when the edges determine it, else None.
    """

    calibration: CameraCalibration
    rms_px: float
    std_px: tuple[float, float, float, float]
    view_rms_px: tuple[float, ...]
    coverage: float
    used: tuple[Path, ...]
    skipped: tuple[Path, ...]
    tone: ToneFit


def _coverage(views: Sequence[FloatArray], size: tuple[int, int]) -> float:
    """Fraction of the image covered by the union of the views' convex hulls (at 1/4 scale)."""
    w, h = (max(1, s // 4) for s in size)
    mask = np.zeros((h, w), np.uint8)
    for v in views:
        hull = cv2.convexHull(np.round(v / 4).astype(np.int32).reshape(-1, 1, 2))
        cv2.fillConvexPoly(mask, hull, 1)
    return float(mask.mean())


def _find_views(
    files: Sequence[Path], board: Board, edges: list[EdgeSamples]
) -> tuple[list[tuple[FloatArray, FloatArray]], list[Path], list[Path], tuple[int, int] | None]:
    """Detections in each file: (views, used, skipped, image size); ConfigError on bad files.
    The pixels across each view's board edges are appended to ``edges`` (the tone curve)."""
    detector = cv2.aruco.CharucoDetector(board.charuco()) if board.is_charuco else None
    size: tuple[int, int] | None = None
    views: list[tuple[FloatArray, FloatArray]] = []
    used: list[Path] = []
    skipped: list[Path] = []
    for f in files:
        gray = read_gray(f)
        if size is None:
            size = (gray.shape[1], gray.shape[0])
        elif (gray.shape[1], gray.shape[0]) != size:
            raise ConfigError(
                f"{f}: image size {gray.shape[1]}x{gray.shape[0]} differs from {size[0]}x{size[1]}"
            )
        found = _detect(gray, board, detector)
        (used if found else skipped).append(f)
        if found:
            views.append(found)
            edges.append(board_edge_samples(gray, found[0], found[1], board.square, board.clear))
    return views, used, skipped, size


def calibrate_intrinsics(
    files: Sequence[Path], board: Board, fix_k3: bool = True
) -> IntrinsicsResult:
    """Calibrate a camera from images of ``board`` (module docstring).

    Parameters
    ----------
    files : sequence of Path
        Images of the board, all of one size.
    board : Board
        The calibration target.
    fix_k3 : bool
        Keep k3 = 0 (recommended for ordinary lenses and few views).

    Raises
    ------
    ConfigError
        Unreadable image, images of different sizes, or the board found in < MIN_VIEWS images.
    """
    edges: list[EdgeSamples] = []
    views, used, skipped, size = _find_views(files, board, edges)
    if len(views) < MIN_VIEWS or size is None:
        kind = "ChArUco board" if board.is_charuco else "chessboard"
        raise ConfigError(
            f"{kind} {board.cols}x{board.rows} found in {len(views)} of {len(files)} images; "
            f"need >= {MIN_VIEWS}"
        )
    obj = [o.astype(np.float32) for o, _ in views]
    img = [i.astype(np.float32).reshape(-1, 1, 2) for _, i in views]
    flags = cv2.CALIB_FIX_K3 if fix_k3 else 0
    rms, k, dist, _, _, std, _, per_view = cv2.calibrateCameraExtended(
        obj, img, size, np.eye(3), np.zeros(5), flags=flags
    )
    tone = fit_tone(EdgeSamples.join(edges))
    calib = CameraCalibration(
        np.asarray(k, dtype=float), np.asarray(dist, dtype=np.float64).ravel()[:5], size,
        tone.tone if tone.determined else None,
    )  # fmt: skip
    s = np.asarray(std, dtype=float).ravel()
    return IntrinsicsResult(
        calib,
        float(rms),
        (float(s[0]), float(s[1]), float(s[2]), float(s[3])),
        tuple(float(e) for e in np.ravel(per_view)),
        _coverage([i for _, i in views], size),
        tuple(used),
        tuple(skipped),
        tone,
    )


def estimate_base(
    frames: Iterable[GrayImage],
    calib: CameraCalibration,
    dictionary: str,
    marker_id: int,
    marker_length: float,
    base_T_marker: RigidTransform,
) -> tuple[RigidTransform, int, int]:
    """``camera_T_base`` averaged over the frames that show the base marker.

    Parameters
    ----------
    frames : iterable of ndarray
        Grey (or colour) frames, e.g. :func:`read_frames`.
    calib : CameraCalibration
        Intrinsics of the camera that took them.
    dictionary, marker_id, marker_length : str, int, float
        The base marker: cv2.aruco dictionary, id, side [m].
    base_T_marker : RigidTransform
        Pose of the marker in the wrist base frame [m].

    Returns
    -------
    (RigidTransform, int, int)
        ``camera_T_base``, the frames that showed the marker, and all frames read.

    Raises
    ------
    ConfigError
        If the marker is seen in fewer than 3 frames, or the frames do not agree.
    """
    if not marker_length > 0:
        raise ConfigError(f"marker length = {marker_length:g} m must be > 0")
    detector = make_detector(dictionary)
    est = BaseMarkerEstimator(calib, marker_length, base_T_marker)
    total = 0
    for frame in frames:
        total += 1
        corners = detect_markers(detector, to_gray(frame)).get(int(marker_id))
        if corners is not None:
            est.add(corners)
    if est.count < 3:
        raise ConfigError(
            f"base marker {dictionary} id {marker_id} found in {est.count} of {total} "
            "images; need >= 3"
        )
    try:
        return est.estimate(), est.count, total
    except SolverError as exc:
        raise ConfigError(str(exc)) from None


def save_transform(path: str | Path, transform: RigidTransform, key: str = "camera_T_base") -> None:
    """Write a 4x4 transform as an OpenCV FileStorage YAML/XML file (read by ``load_transform``)."""
    p = Path(path)
    if not p.parent.is_dir():
        raise ConfigError(f"{p}: cannot write: directory {p.parent} does not exist")
    fs = cv2.FileStorage(str(p), cv2.FileStorage_WRITE)
    if not fs.isOpened():
        raise ConfigError(f"{p}: cannot write")
    try:
        fs.write(key, np.array(transform.matrix))
    finally:
        fs.release()
