"""The result of a closed-loop run: arrays on a uniform grid plus per-step controller data."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["SimResult"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class SimResult:
    """A simulated (or logged) run. Grid arrays have shape (N,), tensions (N, N_t).

    Attributes
    ----------
    t : ndarray
        Uniform time grid [s].
    alpha, alpha_dot : ndarray
        True bending angle |u| [rad] and its rate [rad / s].
    gamma : ndarray
        True bending-plane azimuth [rad].
    ux, uy : ndarray
        True curvature coordinates [rad].
    alpha_ref, alpha_dot_ref : ndarray
        Reference [rad, rad / s].
    alpha_meas, alpha_est : ndarray
        What the controller measured and estimated of alpha [rad].
    v : ndarray
        Virtual acceleration commanded by the outer loop [rad / s^2].
    tensions : ndarray, shape (N, N_t)
        Tendon tensions applied [N].
    tendon_labels : tuple of int
        The paper's number of each tensions column.
    tip_force : ndarray
        Magnitude of the external tip force [N].
    step_t, step_solve_time_s, step_slack : ndarray, shape (K,)
        Per outer step: time [s], QP solve time [s], slack.
    step_iterations : ndarray of int, shape (K,)
    step_ok : ndarray of bool, shape (K,)
    unreachable : int
        Grid points where the tendon limits made the demanded force unreachable.
    disturbance_start : float or None
        Start of the disturbance pulse [s].
    motion_start : float
        Start of the reference move [s].
    diverged_at : float or None
        Time [s] at which the run diverged and was stopped (None: it did not); the arrays end
        there (:mod:`~softwrist.simulation.divergence`).
    divergence : str
        Why it diverged (empty when it did not).
    ux_ref, uy_ref : ndarray or None
        Reference curvature coordinates u_ref [rad] (None: alpha_ref along the true azimuth,
        :attr:`u_ref`).
    """

    t: FloatArray
    alpha: FloatArray
    alpha_dot: FloatArray
    gamma: FloatArray
    ux: FloatArray
    uy: FloatArray
    alpha_ref: FloatArray
    alpha_dot_ref: FloatArray
    alpha_meas: FloatArray
    alpha_est: FloatArray
    v: FloatArray
    tensions: FloatArray
    tendon_labels: tuple[int, ...]
    tip_force: FloatArray
    step_t: FloatArray
    step_solve_time_s: FloatArray
    step_slack: FloatArray
    step_iterations: NDArray[np.int64]
    step_ok: NDArray[np.bool_]
    unreachable: int = 0
    disturbance_start: float | None = None
    motion_start: float = 0.0
    diverged_at: float | None = None
    divergence: str = ""
    ux_ref: FloatArray | None = None
    uy_ref: FloatArray | None = None

    @property
    def diverged(self) -> bool:
        """True when the run diverged and was stopped early."""
        return self.diverged_at is not None

    @property
    def u_ref(self) -> FloatArray:
        """Reference curvature (ux_ref, uy_ref) [rad], shape (N, 2) (without them: alpha_ref
        along the true azimuth gamma)."""
        if self.ux_ref is not None and self.uy_ref is not None:
            return np.column_stack([self.ux_ref, self.uy_ref])
        return self.alpha_ref[:, None] * np.column_stack([np.cos(self.gamma), np.sin(self.gamma)])

    @property
    def planar(self) -> bool:
        """True when the reference stays in one bending plane (a 1-D move along a fixed
        azimuth), False for a 2-D path such as the circle."""
        u = self.u_ref
        a = np.hypot(u[:, 0], u[:, 1])
        if not np.any(a > 0):
            return True
        e = u[int(np.argmax(a))] / float(np.max(a))
        return bool(np.all(np.abs(u[:, 0] * e[1] - u[:, 1] * e[0]) <= 1e-9 * max(1.0, a.max())))

    @property
    def error(self) -> FloatArray:
        """Tracking error alpha_ref - alpha [rad]."""
        return self.alpha_ref - self.alpha
