"""Image files read safely: the size in a file's header is checked before it is decoded.

A decoder allocates what the header claims: a 40-byte PNG that claims 100000 x 100000 pixels
asks for 30 GB (OpenCV stops at its own ``CV_IO_MAX_IMAGE_PIXELS``, 2^30 pixels, with an
exception). :func:`read_image` reads the width and height from the header of a PNG, JPEG, BMP,
TIFF or PGM/PPM file first, refuses an image over :data:`MAX_IMAGE_PIXELS` with a one-line
:class:`~softwrist.errors.ConfigError`, and only then decodes; a file that is empty, of no
known kind, cut short or (a PNG) with a chunk whose CRC does not match is None, with the
reason in :func:`image_problem`.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from softwrist.errors import ConfigError

__all__ = ["MAX_IMAGE_PIXELS", "image_problem", "image_size", "read_image"]

#: Largest image accepted [pixels]: 64 Mpx (8192 x 8192; a 4K camera frame is 8.3 Mpx).
MAX_IMAGE_PIXELS = 1 << 26
#: Bytes of a file read to find its size (a JPEG's frame header follows its metadata).
_HEAD_BYTES = 1 << 18
_JPEG_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}


def _jpeg(head: bytes) -> tuple[int, int] | None:
    i = 2
    while i + 9 <= len(head):
        if head[i] != 0xFF:
            return None
        marker = head[i + 1]
        if marker == 0xFF:  # fill byte
            i += 1
            continue
        (length,) = struct.unpack(">H", head[i + 2 : i + 4])
        if marker in _JPEG_SOF:
            h, w = struct.unpack(">HH", head[i + 5 : i + 9])
            return w, h
        i += 2 + length
    return None


def _tiff(head: bytes) -> tuple[int, int] | None:
    end = "<" if head[:2] == b"II" else ">"
    (ifd,) = struct.unpack(end + "I", head[4:8])
    if ifd + 2 > len(head):
        return None
    (count,) = struct.unpack(end + "H", head[ifd : ifd + 2])
    size: dict[int, int] = {}
    for k in range(count):
        at = ifd + 2 + 12 * k
        if at + 12 > len(head):
            return None
        tag, kind = struct.unpack(end + "HH", head[at : at + 4])
        if tag in (256, 257):
            fmt = end + ("H" if kind == 3 else "I")
            size[tag] = struct.unpack(fmt, head[at + 8 : at + 8 + struct.calcsize(fmt)])[0]
    return (size[256], size[257]) if len(size) == 2 else None


def _pnm(head: bytes) -> tuple[int, int] | None:
    words: list[bytes] = []
    for line in head[2:].split(b"\n"):
        words += line.split(b"#", 1)[0].split()
        if len(words) >= 2:
            break
    try:
        return int(words[0]), int(words[1])
    except (IndexError, ValueError):
        return None


def image_size(head: bytes) -> tuple[int, int] | None:
    """``(width, height)`` [px] from the first bytes of an image file; None if they are not
    the header of a PNG, JPEG, BMP, TIFF or PGM/PPM image."""
    if head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR" and len(head) >= 24:
        w, h = struct.unpack(">II", head[16:24])
        return w, h
    if head[:3] == b"\xff\xd8\xff":
        return _jpeg(head)
    if head[:2] == b"BM" and len(head) >= 26:
        w, h = struct.unpack("<ii", head[18:26])
        return abs(w), abs(h)
    if head[:4] in (b"II*\x00", b"MM\x00*") and len(head) >= 8:
        return _tiff(head)
    if head[:1] == b"P" and head[1:2] in b"123456" and len(head) > 2:
        return _pnm(head)
    return None


def image_problem(path: Path) -> str | None:
    """Why ``path`` cannot be an image (``empty``, ``not an image file``, ``cut short`` ...),
    or None if its header is that of an image of at most :data:`MAX_IMAGE_PIXELS`.

    Raises
    ------
    ConfigError
        If its header claims more than :data:`MAX_IMAGE_PIXELS` pixels (named with the file).
    """
    try:
        with path.open("rb") as fh:
            head = fh.read(_HEAD_BYTES)
    except OSError as exc:
        return f"cannot be read: {exc.strerror or exc}"
    if not head:
        return "empty"
    size = image_size(head)
    if size is None:
        return "not an image file, no PNG, JPEG, BMP, TIFF or PGM/PPM header"
    w, h = size
    if w * h > MAX_IMAGE_PIXELS:
        raise ConfigError(
            f"{path}: its header claims {w} x {h} pixels, over the limit of "
            f"{MAX_IMAGE_PIXELS} pixels (8192 x 8192); not decoded"
        )
    if w == 0 or h == 0:
        return f"its header claims {w} x {h} pixels"
    return _damage(path, head)


def _png_damage(data: bytes) -> str | None:
    """Why the chunks of a PNG are not whole (cut short, a CRC that does not match), or None."""
    at = 8
    while at + 12 <= len(data):
        (n,) = struct.unpack(">I", data[at : at + 4])
        kind, body = data[at + 4 : at + 8], data[at + 8 : at + 8 + n]
        if at + 12 + n > len(data):
            break
        (crc,) = struct.unpack(">I", data[at + 8 + n : at + 12 + n])
        if zlib.crc32(kind + body) != crc:
            return f"corrupt: the CRC of its {kind.decode('latin-1')!r} chunk does not match"
        if kind == b"IEND":
            return None
        at += 12 + n
    return "cut short, no IEND chunk: a truncated file"


def _damage(path: Path, head: bytes) -> str | None:
    """Why a PNG (every chunk's CRC) or a JPEG (its end marker) is damaged, or None: found
    here, before a decoder prints its own messages."""
    if head[:2] == b"\x89P":
        return _png_damage(path.read_bytes())
    if head[:2] == b"\xff\xd8":
        with path.open("rb") as fh:
            fh.seek(max(0, path.stat().st_size - 64))
            if b"\xff\xd9" not in fh.read():
                return "cut short, no end marker: a truncated file"
    return None


def read_image(path: Path, flags: int = cv2.IMREAD_UNCHANGED) -> NDArray[np.uint8] | None:
    """The image ``path`` decoded by OpenCV (``flags``: ``cv2.IMREAD_*``), or None if it is
    not an image or cannot be decoded (cut short, corrupt).

    Raises
    ------
    ConfigError
        If its header claims more than :data:`MAX_IMAGE_PIXELS` pixels.
    """
    if image_problem(path) is not None:
        return None
    try:
        image = cv2.imread(str(path), flags)
    except cv2.error:
        return None
    return None if image is None else np.asarray(image, dtype=np.uint8)
