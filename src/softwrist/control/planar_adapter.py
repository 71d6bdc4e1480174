"""The paper's planar ID-MPC as a two-dimensional controller: one adapter for every loop.

The ID-MPC (:class:`~softwrist.control.inverse_dynamics.IDMPC`) controls the in-plane angle
a = e . u of one bending plane e = (cos gamma, sin gamma). :class:`PlanarAdapter` runs it
through the :class:`~softwrist.control.command.Controller2D` contract, the same way in the rig
simulator, the rig loop and the virtual rig:

1. a frame gives the in-plane angle a = e . u, and a' is estimated: by the finite difference
   of the last two frames (no ``estimator``: the paper's sampled measurement), or by a
   two-state Kalman filter (:class:`~softwrist.control.angle_estimator.AngleEstimator`)
   corrected at each frame's exposure time and predicted at every step (a camera's noisy,
   delayed 30 Hz frames, as the rig loop does);
2. the MPC's outer step runs every ``controller.Ts`` with the path's preview projected on e;
3. every step the inner loop gives the tendon tensions F (feedback linearisation and
   allocation), and the tendon travel that realises them on series-elastic tendons,

       x = B^T (a_pose e) + F / k_t,

   at the pose a_pose of the settings' ``pose`` policy, clipped to +-``pose_bound``: the
   estimated angle, the outer step's prediction a0 + a0' tau + v tau^2 / 2, or the reference.

The defaults, :data:`DEFAULT_POSE` ("reference") with the finite difference, are the same in
simulation, on the rig and in the exported C library. They were chosen by measurement
(``benchmarks/bench_pose_policy.py``, docs/controller.md, "Pose policy and rate estimator"):
with steppers on series-elastic tendons the travel at the reference makes the tendons servo
the wrist towards the reference (35 degree move on the rig preset: RMSE 1.3e-2 rad against
0.28-0.58 rad at the estimated or predicted pose, which lag the 30 Hz camera); the Kalman
filter shortens the move's transient a little but its error grows while holding the pose
(rig preset, 15-20 s: 3e-2 rad against 5e-3 with the finite difference; on the virtual rig's
latency-free frames it holds better, the open question of the docs). With an ideal tension
source the travel is unused and the estimators agree to 2 %.

Health (``docs/health.md``): the adapter keeps the design's clock (re-anchored when the caller's
time is not finite, goes back or jumps, so the outer step keeps its schedule), rejects
implausible frames (the rate gate predicts from the line through the last two accepted frames)
and keeps the outputs finite and in range; :attr:`PlanarAdapter.limits` are the thresholds,
:attr:`PlanarAdapter.health` counts what fired.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from softwrist.control.angle_estimator import AngleEstimator, EstimatorConfig
from softwrist.control.command import Command, Frame, PathLike, StepStats
from softwrist.control.health import (
    Clock,
    Fault,
    FrameGate,
    HealthRecord,
    check_pose,
    clamp_outputs,
    finite,
    health_limits,
)
from softwrist.control.inverse_dynamics import IDMPC
from softwrist.control.paths import LinePath
from softwrist.errors import ConfigError
from softwrist.model.actuation import tendon_travel
from softwrist.model.dynamics import actuation_matrix, dynamics_terms
from softwrist.model.params import WristParams, check_range

__all__ = ["DEFAULT_POSE", "POSE_POLICIES", "PlanarAdapter", "PlanarSettings", "PosePolicy"]

FloatArray = NDArray[np.float64]
PosePolicy = Literal["estimated", "predicted", "reference"]
POSE_POLICIES: tuple[PosePolicy, ...] = ("estimated", "predicted", "reference")
#: The pose policy of every loop (module docstring: the measurement that chose it).
DEFAULT_POSE: PosePolicy = "reference"


@dataclass(frozen=True)
class PlanarSettings:
    """Settings of :class:`PlanarAdapter`.

    Attributes
    ----------
    Ts : float
        Inner period [s] (feedback linearisation and travel rate).
    tendon_stiffness : float
        The controller's tendon stiffness k_t [N/m] for the travel.
    pose : {"estimated", "predicted", "reference"}
        Where the travel's tendon path is evaluated (module docstring; default
        :data:`DEFAULT_POSE`).
    pose_bound : float
        The pose is clipped to +-this [rad] (never pull the wrist beyond the bending limit).
    estimator : EstimatorConfig or None
        The Kalman filter of the frames (None, the default: the finite difference of the last
        two, which holds the pose where the filter's error grows; module docstring).
    """

    Ts: float = 1e-3
    tendon_stiffness: float = 2000.0
    pose: PosePolicy = DEFAULT_POSE
    pose_bound: float = math.inf
    estimator: EstimatorConfig | None = None

    def __post_init__(self) -> None:
        check_range("planar.Ts", self.Ts, 0.0, 1.0, low_open=True, unit="s")
        check_range("planar.tendon_stiffness", self.tendon_stiffness, 0.0, low_open=True)
        if self.pose not in POSE_POLICIES:
            raise ConfigError(f"pose = {self.pose!r}; allowed: {', '.join(POSE_POLICIES)}")
        if not self.pose_bound > 0:
            raise ConfigError(f"pose_bound = {self.pose_bound!r} rad must be > 0")


class PlanarAdapter:
    """Run the planar ID-MPC as a :class:`~softwrist.control.command.Controller2D`.

    Parameters
    ----------
    controller : IDMPC
        The paper's ID-MPC (its ``gamma`` is the bending plane).
    model : WristParams
        The controller's model (its actuation map gives the tendon travels).
    settings : PlanarSettings
        Rate, tendon stiffness, pose policy and estimator.
    """

    def __init__(
        self, controller: IDMPC, model: WristParams, settings: PlanarSettings | None = None
    ) -> None:
        self.ctrl = controller
        self.settings = s = settings or PlanarSettings()
        self.Ts = s.Ts
        self.B = actuation_matrix(model)
        self.e = np.array([math.cos(controller.gamma), math.sin(controller.gamma)])
        self.kf = AngleEstimator(s.estimator) if s.estimator is not None else None
        self._path: PathLike = LinePath()
        m0 = float(dynamics_terms(np.zeros(2), np.zeros(2), model).M[0, 0])
        #: what the health gates found (``docs/health.md``)
        self.health = HealthRecord()
        #: the health gates' thresholds (``docs/health.md``, Section 1)
        self.limits = health_limits(
            model, self.B, m0, Ts=s.Ts, outer_Ts=controller.Ts, tendon_stiffness=s.tendon_stiffness
        )
        self._clock = Clock(self.limits, s.Ts, self.health)
        self._gate = FrameGate(self.limits, self.health)
        self.reset(self._path)

    def reset(self, path: PathLike) -> None:
        """Start at rest; ``path`` gives the previewed reference (projected on the plane).

        Raises
        ------
        ConfigError
            For a path whose start pose is not finite or beyond the bending range
            (``docs/health.md``, Section 6); the state is then untouched.
        """
        u0, ud0, _ = path(np.array([0.0]))
        try:
            check_pose("paper reset", u0[0], ud0[0])
        except ConfigError as exc:
            self.health.flag(Fault.RESET_REFUSED, str(exc))
            raise
        self._path = path
        self.ctrl.reset(0.0, 0.0)
        if self.kf is not None:
            self.kf.reset(0.0)
        self._meas = (0.0, 0.0)  # the finite difference's (a, a') [rad, rad/s]
        self._last: tuple[float, float] | None = None  # its last frame (t_exposure, a)
        self._next = 0.0
        self._t_step, self._v = 0.0, 0.0
        self._x_step = (0.0, 0.0)
        self._clock.reset()
        self._gate.reset()
        self.health.clear_last()
        f = np.full(self.B.shape[1], self.ctrl.settings.pretension)
        travel = tendon_travel(f, np.zeros_like(f), self.settings.tendon_stiffness)
        self._held = Command(f, travel, np.zeros(2), np.zeros(2))

    def _safe(self) -> Command:
        """The last valid command's tensions and travel, v = 0 (``docs/health.md``, 5)."""
        h = self._held
        return Command(h.tensions, h.travel, h.u_est, np.zeros(2))

    def _admit(self, frame: Frame, t: float) -> Frame | None:
        """The frame on the design's clock, or None when a gate rejects it
        (``docs/health.md``, Section 3; the rate gate's prediction is the line through the
        last two accepted frames)."""
        gate = self._gate
        tau_e = self._clock.map(frame.t_exposure)
        if not gate.check(frame, t, tau_e):
            return None
        a = float(self.e @ frame.u)
        if gate.accepted and not gate.admits(a - gate.predict(tau_e), tau_e):
            return None
        gate.accept(tau_e, a)
        return frame if tau_e == frame.t_exposure else Frame(tau_e, frame.u, frame.cov)

    def _recover(self, t: float, a: float) -> None:
        """After a non-finite output: the MPC and the rate estimate restart at rest at the
        last accepted angle ``a`` [rad] (0 when none), the outer step runs next."""
        a = a if math.isfinite(a) and abs(a) <= self.limits.bend_max else 0.0
        self.ctrl.reset(a, 0.0)
        if self.kf is not None:
            self.kf.reset(a)
        self._meas, self._last = (a, 0.0), None
        self._next, self._v = t, 0.0
        self._gate.reset()

    def follow(self, path: PathLike) -> None:
        """Follow ``path`` from the next outer step on, keeping the state."""
        self._path = path

    def _measure(self, t: float, frame: Frame | None) -> tuple[float, float]:
        """(a, a') now [rad, rad/s] (module docstring, step 1)."""
        if frame is not None:
            a = float(self.e @ frame.u)
            if self.kf is not None:
                self.kf.update(min(frame.t_exposure, t), a)
            else:
                rate = self._meas[1]
                if self._last is not None and frame.t_exposure > self._last[0]:
                    rate = (a - self._last[1]) / (frame.t_exposure - self._last[0])
                self._last = (frame.t_exposure, a)
                self._meas = (a, rate)
        if self.kf is None:
            return self._meas
        est = self.kf.predict(t)
        return est.alpha, est.alpha_dot

    def _pose(self, t: float, a: float) -> float:
        s = self.settings
        if s.pose == "predicted":
            tau, (a0, ad0) = t - self._t_step, self._x_step
            a = a0 + ad0 * tau + 0.5 * self._v * tau * tau
        elif s.pose == "reference":
            a = float(self.e @ self._path(np.array([t]))[0][0])
        return min(max(a, -s.pose_bound), s.pose_bound)

    def update(self, t: float, frame: Frame | None) -> Command:
        """One inner step (module docstring); the health gates first (``docs/health.md``: a
        refused call returns the safe output)."""
        self.health.begin(t)
        tau = self._clock.admit(t)
        if tau is None:
            return self._safe()
        t = tau  # the design's clock from here on
        if frame is not None:
            frame = self._admit(frame, t)
        a, ad = self._measure(t, frame)
        mpc: StepStats | None = None
        if t >= self._next - 1e-12:
            p = self.ctrl.settings.p
            u, ud, _ = self._path(t + self.ctrl.Ts * np.arange(1, p + 1))
            step = self.ctrl.step(t, a, ad, u @ self.e, ud @ self.e)
            self._v, self._t_step, self._next = step.v, t, t + self.ctrl.Ts
            self._x_step = (a, ad)
            mpc = step.mpc
        f = travel = np.full(self.B.shape[1], math.nan)
        if math.isfinite(a) and math.isfinite(ad) and math.isfinite(self.ctrl.v):
            f = np.asarray(self.ctrl.tensions(a, ad, t - self._t_step).tensions, dtype=float)
            u_pose = self._pose(t, a) * self.e
            travel = tendon_travel(f, self.B.T @ u_pose, self.settings.tendon_stiffness)
        if not finite(f, travel):
            self.health.flag(Fault.OUTPUT_NONFINITE, "non-finite output: the MPC restarts, held")
            self._recover(t, self._gate.accepted[-1][1] if self._gate.accepted else 0.0)
            return self._safe()
        f, travel = clamp_outputs(f, travel, self.limits, self.health)
        self._held = Command(f, travel, a * self.e, self._v * self.e, mpc)
        return self._held
