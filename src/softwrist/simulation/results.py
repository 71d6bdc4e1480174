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

    @property
    def diverged(self) -> bool:
        """True when the run diverged and was stopped early."""
        return self.diverged_at is not None

    @property
    def error(self) -> FloatArray:
        """Tracking error alpha_ref - alpha [rad]."""
        return self.alpha_ref - self.alpha
