"""Frame sources for the tracker: a camera, a video file or a directory of images.

Every source satisfies :class:`FrameSource`: iterating yields ``(t, image)`` with t the frame
time [s] and image a uint8 array (H, W) or (H, W, 3) (BGR); ``close()`` releases it, and it is a
context manager. A missing or unopenable source raises a one-line
:class:`~softwrist.errors.ConfigError` (bad path) or :class:`~softwrist.errors.DeviceError`
(camera or file that cannot be read).
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from pathlib import Path
from types import TracebackType
from typing import Protocol, Self, runtime_checkable

import cv2
import numpy as np
from numpy.typing import NDArray

from softwrist.errors import ConfigError, DeviceError
from softwrist.hardware.image_files import image_problem, read_image

__all__ = [
    "IMAGE_SUFFIXES",
    "CameraSource",
    "FrameSource",
    "ImageDirSource",
    "VideoFileSource",
    "open_source",
]

# FFmpeg's own messages ("moov atom not found" ...) stay out of the one-line errors; read by
# OpenCV when it first opens a capture, so set before any; a value the user set wins
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")

Image = NDArray[np.uint8]
#: File name endings read by :class:`ImageDirSource` (case-insensitive).
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm")


@runtime_checkable
class FrameSource(Protocol):
    """Anything that yields ``(t [s], image uint8)`` frames and can be closed."""

    def __iter__(self) -> Iterator[tuple[float, Image]]: ...

    def close(self) -> None: ...


class _Closable:
    def close(self) -> None:
        """Release the source (idempotent)."""

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


class ImageDirSource(_Closable):
    """Images in a directory, sorted by file name; t = index / fps.

    Parameters
    ----------
    path : str or Path
        Directory with image files (:data:`IMAGE_SUFFIXES`).
    fps : float
        Frame rate used for the time stamps [Hz].
    """

    def __init__(self, path: str | Path, fps: float = 30.0) -> None:
        self.path = Path(path)
        if not self.path.is_dir():
            raise ConfigError(f"image directory {self.path} not found")
        if not fps > 0:
            raise ConfigError(f"fps must be > 0, got {fps}")
        self.fps = float(fps)
        self.files = sorted(
            p for p in self.path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file()
        )
        if not self.files:
            raise ConfigError(f"image directory {self.path} has no image files")
        #: Why each file that could not be read was not (file name -> reason), as read.
        self.unreadable: dict[str, str] = {}
        for f in self.files:  # every header first: a file claiming a huge image refuses all
            problem = image_problem(f)
            if problem is not None:
                self.unreadable[f.name] = problem
        if len(self.unreadable) == len(self.files):
            raise ConfigError(f"image directory {self.path}: {self.summary()}")

    def summary(self) -> str:
        """What could not be read: ``no readable image of N: a.png: empty; ...`` or ``K
        unreadable of N: ...`` (the first five files named, with why)."""
        names = [f"{name}: {why}" for name, why in self.unreadable.items()]
        more = f" and {len(names) - 5} more" if len(names) > 5 else ""
        n = len(self.unreadable)
        head = "no readable image" if n == len(self.files) else f"{n} unreadable"
        return f"{head} of {len(self.files)}: {'; '.join(names[:5])}{more}"

    def read(self, index: int) -> Image | None:
        """Image number ``index`` (sorted by name), or None if the file cannot be read (its
        reason in :attr:`unreadable`)."""
        f = self.files[index]
        if f.name in self.unreadable:
            return None
        image = read_image(f)
        if image is None:
            self.unreadable[f.name] = image_problem(f) or "cannot be decoded: a corrupt file"
        return image

    def __iter__(self) -> Iterator[tuple[float, Image]]:
        for i, f in enumerate(self.files):
            image = self.read(i)
            if image is None:
                raise DeviceError(f"cannot read image {f}")
            yield i / self.fps, image


class _CaptureSource(_Closable):
    """A cv2.VideoCapture wrapper; subclasses choose the time stamps."""

    def __init__(self, capture: cv2.VideoCapture, what: str) -> None:
        self._cap = capture
        self._what = what
        if not capture.isOpened():
            capture.release()
            raise DeviceError(f"cannot open {what}")

    def _stamp(self, index: int) -> float:
        raise NotImplementedError

    def __iter__(self) -> Iterator[tuple[float, Image]]:
        index = 0
        while True:
            ok, image = self._cap.read()
            if not ok or image is None:
                return
            yield self._stamp(index), np.asarray(image, dtype=np.uint8)
            index += 1

    def close(self) -> None:
        """Release the capture device or file."""
        self._cap.release()


class VideoFileSource(_CaptureSource):
    """Frames of a video file; t from the container's time stamps (or index / fps) [s].

    Parameters
    ----------
    path : str or Path
        A video file OpenCV can decode.
    """

    def __init__(self, path: str | Path) -> None:
        p = Path(path)
        if not p.is_file():
            raise ConfigError(f"video file {p} not found")
        super().__init__(cv2.VideoCapture(str(p)), f"video file {p}")
        fps = float(self._cap.get(cv2.CAP_PROP_FPS))
        self.fps = fps if fps > 0 else 30.0

    def _stamp(self, index: int) -> float:
        ms = float(self._cap.get(cv2.CAP_PROP_POS_MSEC))
        return ms / 1000.0 if ms > 0 or index == 0 else index / self.fps


class CameraSource(_CaptureSource):
    """Live frames of camera ``index``; t = monotonic time since the first frame [s].

    Parameters
    ----------
    index : int
        OpenCV camera index (0 for the first camera).
    size : tuple of int, optional
        Requested ``(width, height)`` [px].
    """

    def __init__(self, index: int, size: tuple[int, int] | None = None) -> None:
        level = cv2.utils.logging.getLogLevel()
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)  # no camera: 1 line
        try:
            capture = cv2.VideoCapture(int(index))
        finally:
            cv2.utils.logging.setLogLevel(level)
        super().__init__(capture, f"camera {index}")
        if size is not None:
            self._cap.set(cv2.CAP_PROP_FRAME_WIDTH, size[0])
            self._cap.set(cv2.CAP_PROP_FRAME_HEIGHT, size[1])
        self._t0: float | None = None

    def _stamp(self, index: int) -> float:
        now = time.monotonic()
        if self._t0 is None:
            self._t0 = now
        return now - self._t0


def open_source(
    spec: str, fps: float = 30.0, size: tuple[int, int] | None = None
) -> ImageDirSource | VideoFileSource | CameraSource:
    """Open ``spec``: a camera index (all digits), a directory of images, or a video file.

    Parameters
    ----------
    spec : str
        ``"0"``, ``"path/to/frames/"`` or ``"video.mp4"``.
    fps : float
        Frame rate for an image directory's time stamps [Hz].
    size : tuple of int, optional
        Requested camera image size ``(width, height)`` [px].
    """
    if spec.isdigit():
        return CameraSource(int(spec), size)
    path = Path(spec)
    if path.is_dir():
        return ImageDirSource(path, fps)
    if path.is_file():
        return VideoFileSource(path)
    raise ConfigError(f"source {spec!r} is neither a camera index, a directory nor a file")
