"""The tracker's settings and its per-frame result (:class:`~.tracking.ArcTracker`).

:class:`TrackerConfig` holds the corner noise model, the edge refinement and the validity
gates; :class:`TrackResult` is one frame's (alpha, gamma), their uncertainty and why a frame
was rejected. Both are re-exported by :mod:`.tracking`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from softwrist.errors import ConfigError
from softwrist.hardware.camera_effects import linearising_lut

__all__ = ["TrackResult", "TrackerConfig"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TrackerConfig:
    """Settings of :class:`ArcTracker`.

    Parameters
    ----------
    length : float
        Wrist section length l [m] (default wrist: 0.075).
    max_reproj_px : float
        Largest accepted RMS corner reprojection error [px].
    max_alpha : float
        Largest accepted bending angle [rad].
    max_iterations : int
        Levenberg-Marquardt iteration limit per start.
    tolerance : float
        Convergence threshold on the step |du| [rad].
    refine_edges : bool
        Refine the detected (SUBPIX) corners by edge-line fitting
        (:func:`~softwrist.hardware.marker_edges.refine_corners_edges`); needs a white margin.
    tone : str or None
        The camera's tone curve, undone before the edges are fitted: ``"srgb"`` (almost every
        8-bit camera), ``"linear"`` or a gamma as text; None: the curve measured with the
        calibration (``CameraCalibration.tone``), ``"srgb"`` when it has none.
    corner_sigma_px : float
        Corner noise [px] added (in quadrature) to the edge fit's scaled covariance; the whole
        corner noise of corners given as pixels.
    edge_noise_scale : float
        Factor on the edge fit's own standard deviations [-].
    raw_corner_sigma_px : float
        Corner noise [px] of corners the edge fit could not refine (detector SUBPIX corners).
    max_chi2_dof : float
        Largest accepted chi2 of the corner residuals against their covariance, per degree of
        freedom (8 V - 2 for V views). Loose on purpose: a chi2 above the degrees of freedom
        inflates Cov(u), which ``max_alpha_std`` then judges; this only refuses corners that
        no constant-curvature pose explains.
    max_alpha_std : float
        Largest accepted standard deviation of alpha [rad] (the frames beyond it are the
        poorly observed ones, bending away from the camera at the far distance, whose errors
        reach 5-14 mrad).
    edge_iterations : int
        Edge fits repeated from their own corners.
    max_edge_shift_cells : float
        Largest accepted corner correction of the edge fit [marker cells].
    """

    length: float = 0.075
    max_reproj_px: float = 1.0
    max_alpha: float = np.pi / 2
    max_iterations: int = 30
    tolerance: float = 1e-8
    refine_edges: bool = True
    tone: str | None = None
    corner_sigma_px: float = 0.01
    edge_noise_scale: float = 2.0
    raw_corner_sigma_px: float = 0.5
    max_chi2_dof: float = 100.0
    max_alpha_std: float = 2e-3
    edge_iterations: int = 2
    max_edge_shift_cells: float = 1.0

    def __post_init__(self) -> None:
        if self.tone is not None:
            linearising_lut(self.tone)  # validates the name
        if min(self.corner_sigma_px, self.raw_corner_sigma_px) <= 0:
            raise ConfigError("corner_sigma_px and raw_corner_sigma_px must be > 0")
        if min(self.max_chi2_dof, self.max_alpha_std, self.max_edge_shift_cells) <= 0:
            raise ConfigError("max_chi2_dof, max_alpha_std and max_edge_shift_cells must be > 0")
        if self.edge_noise_scale <= 0:
            raise ConfigError("edge_noise_scale must be > 0")
        if self.edge_iterations < 1:
            raise ConfigError("edge_iterations must be >= 1")
        if not 0 < self.length < 1.0:
            raise ConfigError(f"wrist length must be in (0, 1) m, got {self.length}")
        if self.max_reproj_px <= 0 or self.max_alpha <= 0:
            raise ConfigError("max_reproj_px and max_alpha must be > 0")
        if self.max_iterations < 1 or self.tolerance <= 0:
            raise ConfigError("max_iterations must be >= 1 and tolerance > 0")


@dataclass(frozen=True)
class TrackResult:
    """The estimate for one frame.

    Attributes
    ----------
    frame : int
        Frame index.
    t : float
        Frame time [s].
    detected : bool
        The tip marker was found.
    valid : bool
        The estimate passed every check; if False, alpha and gamma are NaN.
    alpha, gamma : float
        Bending angle and bending-plane azimuth in (-pi, pi] [rad].
    reproj_px : float
        RMS corner reprojection error of the fit [px] (NaN if not detected).
    iterations : int
        Levenberg-Marquardt iterations used (all starts).
    reason : str
        Why the frame is invalid ("" if valid).
    corners : ndarray (4, 2) or None
        Detected corners [px] (the first view's; ideal pinhole pixels if edge-refined).
    alpha_std, gamma_std : float
        Standard deviations of alpha and gamma [rad] (NaN if not valid).
    cov : ndarray (2, 2) or None
        Covariance of u = (ux, uy) [rad^2].
    chi2 : float
        Corner residuals against their covariance [-].
    views : int
        Views whose corners entered the fit.
    """

    frame: int
    t: float
    detected: bool
    valid: bool
    alpha: float
    gamma: float
    reproj_px: float
    iterations: int = 0
    reason: str = ""
    corners: FloatArray | None = None
    alpha_std: float = float("nan")
    gamma_std: float = float("nan")
    cov: FloatArray | None = None
    chi2: float = float("nan")
    views: int = 0
