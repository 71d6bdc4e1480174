"""The camera's tone curve, measured from the straight edges of a calibration board.

A camera blurs the scene in linear light (lens, pixel area, defocus: symmetric spreads) and
then applies its tone curve. Across a straight black/white edge at signed distance d [px]
(positive on the white side), the linear profile normalised from the black to the white level,
n(d), is then point-symmetric about the edge, so its first moment about the true edge,

    e = -integral (n(d) - H(d)) dd,        H the unit step at d = 0,

is zero. Decoded with the wrong curve, n is bent towards black or white and e is not zero: the
edge appears moved towards one side (what moves every marker edge when the tracker undoes the
wrong curve). The board gives the true edges: the segment between two neighbouring inner corners
of a chessboard or ChArUco board is a black/white edge, and the corners themselves (saddle
points, point-symmetric in any tone curve) do not move with the curve.

:func:`board_edge_samples` takes the pixels within ``reach`` of the middle half of each such
segment; :func:`edge_offsets` is e of every edge for a decoding table, e ~ -(2 R / N) sum_k
(n_k - H(d_k)) over its N pixels in the band |d| <= R (pixel centres cover the band evenly; the
sum has no end effects since n - H vanishes away from the edge). :func:`fit_tone` solves
mean e(gamma) = 0 for a power law v = x^(1/gamma) by bisection (e grows with gamma), and names the
curve ``"srgb"`` or ``"linear"`` when that curve's mean e is within its uncertainty (or
0.01 px) of zero.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from softwrist.hardware.camera_effects import linearising_lut

__all__ = [
    "EdgeSamples",
    "ToneFit",
    "board_edge_samples",
    "edge_offsets",
    "fit_tone",
    "marker_ring_samples",
]

FloatArray = NDArray[np.float64]
#: Mean edge offset [px] below which a named curve is taken as fitting.
NAMED_TOLERANCE_PX = 0.01
#: Standard error of the mean edge offset [px] above which the edges do not determine a curve.
MAX_STD_PX = 0.03
#: Narrowest band [px] either side of an edge that is measured.
MIN_REACH_PX = 2.0
_MIN_CONTRAST = 20.0  # grey levels between the two sides of a usable edge
_GAMMA_RANGE = (0.4, 4.0)


@dataclass(frozen=True)
class EdgeSamples:
    """Pixels across straight black/white edges.

    Attributes
    ----------
    d : ndarray, shape (n,)
        Signed distance of each pixel centre from its edge [px], positive on the white side.
    codes : ndarray, shape (n,), uint8
        The pixels' grey levels.
    edge : ndarray, shape (n,), int
        Index of each pixel's edge, 0 .. n_edges - 1.
    reach : ndarray, shape (n_edges,)
        Half width R of each edge's band [px].
    """

    d: FloatArray
    codes: NDArray[np.uint8]
    edge: NDArray[np.intp]
    reach: FloatArray

    @property
    def n_edges(self) -> int:
        """Number of edges."""
        return int(self.reach.size)

    @staticmethod
    def join(parts: list[EdgeSamples]) -> EdgeSamples:
        """One set of samples from several (edge indices renumbered)."""
        first = np.cumsum([0] + [p.n_edges for p in parts])[:-1]  # each part's first edge
        edges = [p.edge + int(o) for p, o in zip(parts, first, strict=True)]
        return EdgeSamples(
            np.concatenate([np.zeros(0)] + [p.d for p in parts]),
            np.concatenate([np.zeros(0, np.uint8)] + [p.codes for p in parts]),
            np.concatenate([np.zeros(0, np.intp), *edges]),
            np.concatenate([np.zeros(0)] + [p.reach for p in parts]),
        )


def _segment(
    gray: NDArray[np.uint8], a: FloatArray, b: FloatArray, reach: float, end: float = 0.25
) -> tuple[FloatArray, NDArray[np.uint8]] | None:
    """(d, codes) of the pixels within ``reach`` of a -> b, at fractions ``end`` .. 1 - ``end``
    of it, d positive on the brighter side; None when the edge has too little contrast or
    leaves the image."""
    length = float(np.hypot(*(b - a)))
    u = (b - a) / length
    nrm = np.array([-u[1], u[0]])
    lo = np.floor(np.minimum(a, b) - reach - 1).astype(int)
    hi = np.ceil(np.maximum(a, b) + reach + 1).astype(int)
    h, w = gray.shape
    if lo.min() < 0 or hi[0] >= w or hi[1] >= h:
        return None
    ys, xs = np.mgrid[lo[1] : hi[1] + 1, lo[0] : hi[0] + 1]
    rel = np.column_stack([xs.ravel() - a[0], ys.ravel() - a[1]])
    t = rel @ u / length
    d = rel @ nrm
    keep = (t > end) & (t < 1.0 - end) & (np.abs(d) <= reach)
    d = d[keep]
    codes = gray[ys.ravel()[keep], xs.ravel()[keep]]
    far = np.abs(d) > 0.75 * reach
    plus, minus = codes[far & (d > 0)], codes[far & (d < 0)]
    if plus.size == 0 or minus.size == 0:
        return None
    contrast = float(plus.mean()) - float(minus.mean())
    if abs(contrast) < _MIN_CONTRAST:
        return None
    return (d if contrast > 0 else -d), codes


def board_edge_samples(
    gray: NDArray[np.uint8],
    board_points: FloatArray,
    image_points: FloatArray,
    square: float,
    clear: float = 0.5,
) -> EdgeSamples:
    """The pixels across every black/white edge between neighbouring board corners.

    The band reaches at most 4 px, 0.3 of the edge's length and 0.45 ``clear`` of it to
    either side (the black and white levels are read in its outer quarter, which must be clear
    of the blur of any other edge); an edge whose band would reach less than
    :data:`MIN_REACH_PX` is left out (a ChArUco board's narrow white margins seen small).

    Parameters
    ----------
    gray : ndarray (H, W), uint8
        One view of the board.
    board_points : ndarray, shape (n, 3)
        The corners on the board [m].
    image_points : ndarray, shape (n, 2)
        Their refined image positions [px].
    square : float
        Side of one board square [m].
    clear : float
        Depth of plain square on either side of an edge, as a fraction of the side (0.5 on a
        chessboard; a ChArUco board's white squares hold markers, (square - marker) / 2).
    """
    obj = np.asarray(board_points, dtype=float)[:, :2]
    img = np.asarray(image_points, dtype=float).reshape(-1, 2)
    gap = np.hypot(*(obj[:, None, :] - obj[None, :, :]).transpose(2, 0, 1))
    pairs = np.argwhere(np.triu(np.abs(gap - square) < 1e-6 * square))
    parts: list[EdgeSamples] = []
    for i, j in pairs:
        length = float(np.hypot(*(img[j] - img[i])))
        reach = math.floor(min(4.0, 0.3 * length, 0.45 * clear * length) * 4) / 4
        if reach < MIN_REACH_PX:
            continue  # too little plain square beside the edge for its levels
        got = _segment(gray, img[i], img[j], reach)
        if got is not None:
            d, codes = got
            parts.append(EdgeSamples(d, codes, np.zeros(d.size, np.intp), np.array([reach])))
    return EdgeSamples.join(parts)


def _rotate(p: FloatArray, quarter: int, centre: float) -> FloatArray:
    """Marker cell coordinates (n, 2) turned by ``quarter`` x 90 deg about the centre."""
    q = np.asarray(p, dtype=float) - centre
    for _ in range(quarter % 4):
        q = np.column_stack([-q[:, 1], q[:, 0]])
    return q + centre


def marker_ring_samples(
    gray: NDArray[np.uint8], to_image: Callable[[FloatArray], FloatArray], cells: int
) -> EdgeSamples:
    """The pixels across the inner edges of a marker's black border where a white cell meets it.

    ``to_image`` maps marker cell coordinates (n, 2) (0 .. ``cells`` across the black square,
    x right, y down from its top-left corner) to image pixels (n, 2), e.g. the homography of
    the tracker's corners. The border ring is one cell wide; along each of its four inner
    sides, the cells of the code that are white make a black/white edge a cell inside the
    outer one (the middle 40 % of each cell's side, away from the neighbouring cells).
    """
    top = [(j, np.array([[j, 1.0], [j + 1, 1.0], [j + 0.5, 1.5], [j + 0.5, 0.5]]))
           for j in range(1, cells - 1)]  # fmt: skip
    h, w = gray.shape
    parts: list[EdgeSamples] = []
    for quarter in range(4):
        for _, pts in top:
            a, b, inner, ring = to_image(_rotate(pts, quarter, cells / 2))
            cx, cy = np.round(np.array([inner, ring])).astype(int).T
            if cx.min() < 1 or cy.min() < 1 or cx.max() >= w - 1 or cy.max() >= h - 1:
                continue
            levels = [
                float(gray[y - 1 : y + 2, x - 1 : x + 2].mean())
                for x, y in zip(cx, cy, strict=True)
            ]
            if levels[0] - levels[1] < _MIN_CONTRAST:
                continue  # a black cell of the code: no edge there
            reach = math.floor(min(3.0, 0.2 * float(np.hypot(*(b - a)))) * 4) / 4
            got = _segment(gray, a, b, reach, end=0.3) if reach >= 1.0 else None
            if got is not None:
                d, codes = got
                parts.append(EdgeSamples(d, codes, np.zeros(d.size, np.intp), np.array([reach])))
    return EdgeSamples.join(parts)


def edge_offsets(samples: EdgeSamples, lut: NDArray[np.float32]) -> FloatArray:
    """The first moment e [px] of every edge's profile decoded with ``lut`` (module
    docstring), shape (n_edges,): 0 for the camera's own curve, > 0 when the decoding makes
    mid-grey too dark (the edge appears moved to the white side)."""
    n_e, k = samples.n_edges, samples.edge
    lin = np.asarray(lut, dtype=float)[samples.codes]
    reach = samples.reach[k]
    far = np.abs(samples.d) > 0.75 * reach
    white, black = far & (samples.d > 0), far & (samples.d < 0)

    def level(mask: NDArray[np.bool_]) -> FloatArray:
        total = np.bincount(k[mask], lin[mask], minlength=n_e)
        return total / np.maximum(np.bincount(k[mask], minlength=n_e), 1)

    lo, hi = level(black), level(white)
    n = (lin - lo[k]) / (hi - lo)[k]
    step = np.where(samples.d > 0, 1.0, np.where(samples.d < 0, 0.0, 0.5))
    residual = np.bincount(k, n - step, minlength=n_e)
    count = np.maximum(np.bincount(k, minlength=n_e), 1)
    return np.asarray(-2.0 * samples.reach * residual / count, dtype=float)


@dataclass(frozen=True)
class ToneFit:
    """A tone curve measured by :func:`fit_tone`.

    Attributes
    ----------
    tone : str
        ``"srgb"``, ``"linear"`` or a power law's gamma as text (what ``TrackerConfig.tone``
        and the calibration file take).
    gamma : float
        The power law that centres the edges (NaN when the edges cannot tell).
    offsets_px : dict of str to float
        Mean edge offset [px] decoded with each of ``"linear"``, ``"srgb"`` and the fitted gamma.
    std_px : float
        Standard error of a mean edge offset [px].
    edges : int
        Edges measured.
    determined : bool
        False when the edges are too sharp or too few to tell sRGB from linear (``tone`` is
        then ``"srgb"``, the usual 8-bit camera's).
    """

    tone: str
    gamma: float
    offsets_px: dict[str, float]
    std_px: float
    edges: int
    determined: bool


def _mean_offset(samples: EdgeSamples, tone: str) -> tuple[float, float]:
    e = edge_offsets(samples, linearising_lut(tone))
    return float(e.mean()), float(e.std(ddof=1) / math.sqrt(e.size))


def fit_tone(samples: EdgeSamples) -> ToneFit:
    """The tone curve that centres the board's edges (module docstring); needs >= 10 edges."""
    if samples.n_edges < 10:
        return ToneFit("srgb", math.nan, {}, math.nan, samples.n_edges, False)
    lo, hi = _GAMMA_RANGE
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if _mean_offset(samples, f"{mid:.6f}")[0] > 0:
            hi = mid
        else:
            lo = mid
    gamma = 0.5 * (lo + hi)
    offsets = {name: _mean_offset(samples, name) for name in ("linear", "srgb")}
    fitted, se = _mean_offset(samples, f"{gamma:.6f}")
    tol = max(3.0 * se, NAMED_TOLERANCE_PX)
    fits = [name for name, (e, _) in offsets.items() if abs(e) <= tol]
    report = {name: e for name, (e, _) in offsets.items()} | {f"{gamma:.2f}": fitted}
    edge_of_range = min(gamma - _GAMMA_RANGE[0], _GAMMA_RANGE[1] - gamma) < 1e-3
    if len(fits) == 2 or edge_of_range or not se <= MAX_STD_PX:
        return ToneFit("srgb", math.nan, report, se, samples.n_edges, False)
    tone = fits[0] if fits else f"{gamma:.2f}"
    return ToneFit(tone, gamma, report, se, samples.n_edges, True)
