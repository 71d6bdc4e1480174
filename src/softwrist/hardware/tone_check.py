"""Whether the tracker's frames fit the tone curve it undoes: warned once.

The tracker fits the marker's four outer edges in linear light, after undoing the tone curve
it was given. With the wrong curve every black/white edge appears moved by some delta towards
its dark (or its bright) side (:mod:`~softwrist.hardware.tone_fit`): the outer edges inwards, so
the corners describe a square shrunk by delta a side. The inner edges of the black border ring,
where a white cell of the code meets it, are then predicted (by the corners' homography) a
fraction 1 - 2 / cells of delta inside their true place, and are themselves seen delta
outwards, so their first moment about the prediction is about 2 delta (1 - 1 / cells): zero
with the right curve, whatever the pose.

:class:`ToneCheck` averages that offset per frame over the frames and, once ``min_frames``
frames give a mean above both ``min_offset_px`` and four standard errors, raises one
:class:`~softwrist.errors.MismatchWarning` saying what to do; after ``max_frames`` frames that fit
it stops. ``benchmarks/bench_mismatch_checks.py`` prints the offset on rendered frames for each
pair of curves.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from numpy.typing import NDArray

from softwrist.errors import MismatchWarning
from softwrist.hardware.tone_fit import EdgeSamples, edge_offsets

__all__ = ["ToneCheck"]


class ToneCheck:
    """Once-only warning for frames off the tracker's tone curve (module docstring).

    Parameters
    ----------
    tone : str
        The curve the tracker undoes.
    lut : ndarray (256,) float32
        Its decoding table (:func:`~softwrist.hardware.camera_effects.linearising_lut`).
    min_frames : int
        Frames with ring edges before the mean is judged.
    min_offset_px : float
        Mean offset [px] below which the frames fit.
    max_frames : int
        Frames with ring edges after which the check is done (a camera's curve does not change
        from frame to frame; the check costs about 1 ms a frame).

    Attributes
    ----------
    frames : int
        Frames that had ring edges.
    mean_px : float
        Mean over those frames of their mean ring-edge offset [px] (NaN before one).
    """

    def __init__(
        self,
        tone: str,
        lut: NDArray[np.float32],
        min_frames: int = 10,
        min_offset_px: float = 0.15,
        max_frames: int = 30,
    ) -> None:
        self.tone = tone
        self.lut = lut
        self.min_frames = min_frames
        self.min_offset_px = min_offset_px
        self.max_frames = max_frames
        self.frames = 0
        self._sum = self._sum_sq = 0.0
        self.warned = False

    @property
    def mean_px(self) -> float:
        """Mean ring-edge offset over the frames [px] (NaN before one)."""
        return self._sum / self.frames if self.frames else math.nan

    @property
    def done(self) -> bool:
        """True once warned, or after ``max_frames`` frames that fit."""
        return self.warned or self.frames >= self.max_frames

    def add(self, samples: EdgeSamples) -> None:
        """One frame's ring edges (:func:`~softwrist.hardware.tone_fit.marker_ring_samples`)."""
        if samples.n_edges == 0:
            return
        e = float(np.mean(edge_offsets(samples, self.lut)))
        if not math.isfinite(e):
            return
        self.frames += 1
        self._sum += e
        self._sum_sq += e * e
        if self.warned or self.frames < self.min_frames:
            return
        mean = self.mean_px
        var = max(self._sum_sq / self.frames - mean * mean, 0.0)
        se = math.sqrt(var / (self.frames - 1))
        if abs(mean) > max(4.0 * se, self.min_offset_px):
            self.warned = True
            warnings.warn(
                f"the frames do not fit the tone curve {self.tone!r} the tracker undoes: the "
                f"marker's inner edges sit {mean:+.2f} px (+- {se:.2f}) from where its outer "
                f"edges put them in linear light over {self.frames} frames, and frames are "
                "refused or biased; measure the curve with 'softwrist calibrate camera' (it is "
                "stored in the calibration file) or set it (--tone srgb or linear, "
                "TrackerConfig.tone)",
                MismatchWarning,
                stacklevel=4,
            )
