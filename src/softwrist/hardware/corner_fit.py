"""The constant-curvature corner model, its weighted least-squares fit and its uncertainty.

For a curvature ``u = (ux, uy) = alpha (cos gamma, sin gamma)`` the model predicts the tip
marker's four corners in ideal pinhole pixels (docs/model.md 2). One camera gives 8 residuals,
V cameras 8 V (:class:`StackedModel`). :func:`fit_curvature` minimises ``|S (p(u) - y)|^2`` with
S the square root of the corners' information matrix (the inverse of their covariance), and
:func:`curvature_covariance` gives the covariance of u at the solution,

    Cov(u) = max(1, chi2 / (m - 2)) (J^T W J)^-1,   chi2 = r^T W r,

with J = dp/du, W = S^T S and m the number of residuals: the corner covariance propagated
through the fit, inflated when the residuals are larger than that covariance explains.
:func:`arc_std` turns Cov(u) into standard deviations of alpha and gamma.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from softwrist.hardware.camera_model import (
    CameraCalibration,
    MarkerConfig,
    RigidTransform,
    marker_object_points,
    undistort_pixels,
)

__all__ = [
    "CornerModel",
    "DepthModel",
    "StackedModel",
    "arc_std",
    "curvature_covariance",
    "fit_curvature",
    "plate_depth",
]

FloatArray = NDArray[np.float64]
_H = 1e-7  # forward-difference step of the Jacobian [rad]
_STEPS = np.array([[0.0, 0.0], [_H, 0.0], [0.0, _H]])


class CornerModel:
    """Pinhole corner prediction p(u) for batches of curvatures u (n, 2) -> (n, 8) [px].

    Closed form of docs/model.md 2 in (ux, uy): with a = |u|, s = sinc(a),
    c = cosc(a) = sinc(a / 2)^2 / 2, and for a corner q in the tip frame d = ux qx + uy qy,
    e = l - d, f = s qz + c e, the corner in the base frame is
    ``T_tip(u) q = (qx + ux f, qy + uy f, qz (1 - c a^2) + s e)``; then
    ``uvw = K R_cb (T_tip q) + K t_cb`` and p = (u / w, v / w).
    """

    def __init__(
        self, k: FloatArray, camera_T_base: RigidTransform, marker: MarkerConfig, length: float
    ) -> None:
        self.a = k @ camera_T_base.rotation
        self.b = k @ camera_T_base.translation
        q = marker.tip_T_marker.apply(marker_object_points(marker.length))  # (4, 3)
        self.qx, self.qy, self.qz = q[:, 0], q[:, 1], q[:, 2]
        self.length = length

    def __call__(self, u: FloatArray) -> FloatArray:
        uvw = self._uvw(u)
        return (uvw[..., :2] / uvw[..., 2:3]).reshape(len(u), 8)

    def depth(self, u: FloatArray) -> FloatArray:
        """Camera-frame depth z [m] of the marker's centre (the mean of its corners), (n,)."""
        return np.asarray(self._uvw(u)[..., 2].mean(axis=1), dtype=float)

    def _uvw(self, u: FloatArray) -> FloatArray:
        ux, uy = u[:, 0:1], u[:, 1:2]
        a2 = ux * ux + uy * uy
        a = np.sqrt(a2) + 1e-300  # sin(a) / a is exact to rounding for tiny a; no 0 / 0
        s = np.sin(a) / a
        c = 0.5 * (np.sin(0.5 * a) / (0.5 * a)) ** 2
        e = self.length - (ux * self.qx + uy * self.qy)  # (n, 4)
        f = s * self.qz + c * e
        pts = np.stack([self.qx + ux * f, self.qy + uy * f, self.qz * (1.0 - c * a2) + s * e], -1)
        return np.asarray(pts @ self.a.T + self.b, dtype=float)  # (n, 4, 3)


class StackedModel:
    """Several views of the same marker: the corner models' outputs side by side, (n, 8 V)."""

    def __init__(self, models: Sequence[CornerModel]) -> None:
        self.models = list(models)

    def __call__(self, u: FloatArray) -> FloatArray:
        return np.concatenate([m(u) for m in self.models], axis=1)


class DepthModel:
    """A corner model with the marker centre's depth appended, (n, m + 1): the corners [px]
    of ``model`` and the depth [m] seen by ``view``."""

    def __init__(self, model: CornerModel | StackedModel | DepthModel, view: CornerModel) -> None:
        self.model, self.view = model, view

    def __call__(self, u: FloatArray) -> FloatArray:
        return np.concatenate([self.model(u), self.view.depth(u)[:, None]], axis=1)


Model = CornerModel | StackedModel | DepthModel


def plate_depth(
    depth: NDArray[np.floating], corners_px: FloatArray, ideal: FloatArray, calib: CameraCalibration
) -> tuple[float, float] | None:
    """Depth [m] of the marker's centre and its variance [m^2] from a registered depth image.

    The pixels inside the detected square shrunk by 20 % about its centre (away from the
    edges' mixed returns) are fitted with a plane in inverse depth, ``1/z = a x + b y + c``
    in ideal pinhole pixels (exact for a plane; a stereo camera's noise sigma_z = k z^2 is
    uniform in 1/z), which is evaluated at the centre of the square (where its diagonals
    meet in ``ideal``, (4, 2)). The variance is the fit's, from its residuals with n - 3
    degrees of freedom. None with fewer than 12 valid pixels.

    Parameters
    ----------
    depth : ndarray (H, W)
        Depth [m], NaN or <= 0 where there is no return; registered to the camera image.
    corners_px : ndarray (4, 2)
        The marker's corners in that image [px] (with distortion).
    ideal : ndarray (4, 2)
        The same corners in ideal pinhole pixels [px].
    calib : CameraCalibration
        The camera (to undistort the pixels).
    """
    c = np.asarray(corners_px, dtype=float)
    inner = c.mean(0) + 0.8 * (c - c.mean(0))
    h, w = depth.shape
    lo = np.clip(np.floor(inner.min(0)), 0, [w - 1, h - 1]).astype(int)
    hi = np.clip(np.ceil(inner.max(0)) + 1, 0, [w, h]).astype(int)
    ys, xs = np.mgrid[lo[1] : hi[1], lo[0] : hi[0]]
    pix = np.column_stack([xs.ravel(), ys.ravel()]).astype(float)
    edge = np.roll(inner, -1, axis=0) - inner
    rel = pix[:, None, :] - inner[None]
    cross = edge[None, :, 0] * rel[..., 1] - edge[None, :, 1] * rel[..., 0]
    z = np.asarray(depth[lo[1] : hi[1], lo[0] : hi[0]], dtype=float).ravel()
    keep = (np.all(cross >= 0, axis=1) | np.all(cross <= 0, axis=1)) & np.isfinite(z) & (z > 0)
    if int(np.sum(keep)) < 12:
        return None
    xy = undistort_pixels(pix[keep], calib)
    a = np.column_stack([xy, np.ones(len(xy))])
    coef, *_ = np.linalg.lstsq(a, 1.0 / z[keep], rcond=None)
    r = a @ coef - 1.0 / z[keep]
    var_w = float(r @ r) / (len(r) - 3)
    p, q = ideal[2] - ideal[0], ideal[3] - ideal[1]  # the diagonals
    s = np.linalg.solve(np.column_stack([p, -q]), ideal[1] - ideal[0])[0]
    x0 = np.array([*(ideal[0] + s * p), 1.0])
    w0 = float(x0 @ coef)
    if w0 <= 0:
        return None
    var_c = var_w * float(x0 @ np.linalg.solve(a.T @ a, x0))
    return 1.0 / w0, var_c / w0**4


def jacobian(model: Model, u: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Prediction p(u) (m,) and forward-difference Jacobian dp/du (m, 2) [px/rad]."""
    p = model(np.asarray(u, dtype=float) + _STEPS)
    return p[0], ((p[1:] - p[0]) / _H).T


def fit_curvature(
    model: Model,
    target: FloatArray,
    u0: FloatArray,
    max_iterations: int = 30,
    tolerance: float = 1e-8,
    sqrt_info: FloatArray | None = None,
) -> tuple[FloatArray, float, bool, int]:
    """Levenberg-Marquardt fit of u = (ux, uy) [rad] to undistorted corners (m,) [px].

    Parameters
    ----------
    model : CornerModel or StackedModel
        p(u), batched.
    target : ndarray, shape (m,)
        Measured corners [px].
    u0 : ndarray, shape (2,)
        Start [rad].
    max_iterations : int
        Iteration limit.
    tolerance : float
        Convergence threshold on the step |du| [rad].
    sqrt_info : ndarray (m, m), optional
        S with S^T S the corners' information matrix [1/px] (default: identity).

    Returns
    -------
    tuple
        ``(u, rms_px, converged, iterations)``; rms_px is the plain (unweighted) RMS corner
        reprojection error [px] at u.
    """
    s = sqrt_info if sqrt_info is not None else np.eye(len(target))
    u = np.asarray(u0, dtype=float).copy()
    lam, converged, it = 1e-3, False, 0
    p = model(u + _STEPS)
    r = s @ (p[0] - target)
    cost = float(r @ r)
    for it in range(1, max_iterations + 1):  # noqa: B007
        jac = s @ ((p[1:] - p[0]) / _H).T
        jtj, jtr = jac.T @ jac, jac.T @ r
        du = -np.linalg.solve(jtj + lam * np.diag(np.diag(jtj) + 1e-12), jtr)
        p_new = model(u + du + _STEPS)
        r_new = s @ (p_new[0] - target)
        cost_new = float(r_new @ r_new)
        if cost_new <= cost:
            u, p, r, cost, lam = u + du, p_new, r_new, cost_new, max(lam / 5, 1e-9)
            if float(np.max(np.abs(du))) < tolerance:
                converged = True
                break
        else:
            lam *= 8
            if lam > 1e8:
                converged = float(np.max(np.abs(du))) < 1e3 * tolerance
                break
    plain = p[0] - target
    return u, float(np.sqrt(plain @ plain / (len(target) / 2))), converged, it


def curvature_covariance(
    model: Model, target: FloatArray, u: FloatArray, corner_cov: FloatArray
) -> tuple[FloatArray, float]:
    """Cov(u) (2, 2) [rad^2] and chi2 at the solution u (see the module docstring)."""
    p, jac = jacobian(model, u)
    w = np.linalg.inv(corner_cov)
    r = p - target
    chi2 = float(r @ w @ r)
    dof = max(len(target) - 2, 1)
    cov = max(1.0, chi2 / dof) * np.linalg.inv(jac.T @ w @ jac)
    return np.asarray(cov, dtype=float), chi2


def arc_std(u: FloatArray, cov: FloatArray) -> tuple[float, float]:
    """Standard deviations of alpha = |u| and gamma = atan2(uy, ux) [rad], first order."""
    a2 = float(u @ u)
    if a2 <= 0:
        return float(np.sqrt(np.trace(cov) / 2)), float("inf")
    a = np.sqrt(a2)
    ga = u / a
    gg = np.array([-u[1], u[0]]) / a2
    return float(np.sqrt(ga @ cov @ ga)), float(np.sqrt(gg @ cov @ gg))
