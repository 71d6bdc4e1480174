"""The paper's inverse-dynamics MPC (ID-MPC), docs/model.md Section 7.

Outer loop, every Ts: a linear MPC on the double integrator alpha'' = v with state
x = [alpha', alpha] (the paper's ordering), exact zero-order-hold discretisation

    Ad = [[1, 0], [Ts, 1]],   Bd = [Ts, Ts^2 / 2]^T,   y = x,

horizons p = 10, m = 5, MATLAB-default weights, a soft bound |alpha| <= pi/4 and a hard bound
on the MV rate; it returns the virtual acceleration v, held over Ts.

Inner loop, at the plant rate (inside the integrator in simulation): feedback linearisation

    Q_alpha = M(a) v + C(a) a'^2 + kb a + beta a' + G(a),     F_net = Q_alpha / D,

evaluated at the measured (or estimated) state, or at the MPC's predicted state (the paper's
wording), then a tendon allocation that holds the out-of-plane generalised force at zero.
The motion is planar at a fixed azimuth ``gamma``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from softwrist.control.allocation import Allocation, TendonAllocator
from softwrist.control.health import check_pose
from softwrist.control.mpc import LinearMPC, MPCStepResult
from softwrist.control.mpc_settings import MPCSettings
from softwrist.errors import ConfigError
from softwrist.model.compiled import CompiledWrist
from softwrist.model.dynamics import damping_coefficient
from softwrist.model.params import MAX_TENSION, WristParams, check_range
from softwrist.model.planar import moment_arm, paper_printed_polynomials, planar_terms
from softwrist.model.table import frozen_array

__all__ = ["IDMPC", "IDMPCSettings", "IDMPCStep", "IDMPCTable", "double_integrator"]

_new = object.__new__

FloatArray = NDArray[np.float64]
Linearization = Literal["estimated", "predicted"]


def double_integrator(ts: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Exact ZOH discretisation of alpha'' = v with x = [alpha', alpha]: (Ad, Bd, C)."""
    return np.array([[1.0, 0.0], [ts, 1.0]]), np.array([[ts], [ts * ts / 2]]), np.eye(2)


@dataclass(frozen=True)
class IDMPCSettings:
    """Settings of the ID-MPC; defaults reproduce the paper's simulation (docs/model.md 9.1).

    Attributes
    ----------
    Ts : float
        MPC sample time [s] (an assumption; the paper does not give it).
    p, m : int
        Prediction and control horizons [steps] (paper: 10 and 5); ``m`` may be a blocking
        vector.
    weight_alpha, weight_alpha_dot : float
        Output weights on alpha and alpha' (MATLAB default 1).
    weight_dv, weight_v : float
        MV-rate and MV weights (MATLAB defaults 0.1 and 0).
    alpha_max : float
        Soft bound on |alpha| [rad] (paper: pi/4).
    ecr_alpha : float
        Its ECR (0 makes it hard).
    dv_max : float
        Hard bound on the MV change per step [rad / s^2].
    rho_eps : float
        Slack weight (MATLAB default 1e5).
    scale_alpha, scale_alpha_dot, scale_v : float
        Scale factors [rad, rad / s, rad / s^2] (MATLAB default 1); weights are divided by them.
    preview : bool
        Use the future reference over the horizon (needed to reproduce the paper).
    estimator : bool
        MATLAB's offset-free Kalman estimator; False feeds back the measured state.
    linearization : {"estimated", "predicted"}
        State at which M, C, kb a are evaluated in the inner loop.
    pretension : float
        Tendon pretension [N].
    max_iter : int
        QP iteration cap.
    """

    Ts: float = 0.1
    p: int = 10
    m: int | tuple[int, ...] = 5
    weight_alpha: float = 1.0
    weight_alpha_dot: float = 1.0
    weight_dv: float = 0.1
    weight_v: float = 0.0
    alpha_max: float = math.pi / 4
    ecr_alpha: float = 1.0
    dv_max: float = 50.0
    rho_eps: float = 1e5
    scale_alpha: float = 1.0
    scale_alpha_dot: float = 1.0
    scale_v: float = 1.0
    preview: bool = True
    estimator: bool = False
    linearization: Linearization = "estimated"
    pretension: float = 1.0
    max_iter: int = 200

    def __post_init__(self) -> None:
        if self.linearization not in ("estimated", "predicted"):
            raise ConfigError(
                f"linearization = {self.linearization!r} is unknown; allowed 'estimated', "
                "'predicted'"
            )
        check_range("alpha_max", self.alpha_max, 0.0, math.pi / 2, low_open=True, unit="rad")
        check_range("dv_max", self.dv_max, 0.0, 1e6, low_open=True, unit="rad/s^2")
        check_range("pretension", self.pretension, 0.0, MAX_TENSION, unit="N")
        self.mpc_settings()  # validates Ts, p, m, weights, ECRs

    def mpc_settings(self) -> MPCSettings:
        """The linear-MPC settings of the outer loop (outputs ordered [alpha', alpha])."""
        return MPCSettings(
            Ts=self.Ts,
            p=self.p,
            m=self.m,
            weight_y=(self.weight_alpha_dot, self.weight_alpha),
            weight_u=self.weight_v,
            weight_du=self.weight_dv,
            y_min=(-math.inf, -self.alpha_max),
            y_max=(math.inf, self.alpha_max),
            ecr_y_min=(1.0, self.ecr_alpha),
            ecr_y_max=(1.0, self.ecr_alpha),
            du_min=-self.dv_max,
            du_max=self.dv_max,
            rho_eps=self.rho_eps,
            scale_y=(self.scale_alpha_dot, self.scale_alpha),
            scale_u=self.scale_v,
            preview=self.preview,
            estimator=self.estimator,
            max_iter=self.max_iter,
        )


@dataclass(frozen=True, eq=False)
class IDMPCStep:
    """One outer-loop step.

    Attributes
    ----------
    t : float
        Time of the step [s].
    v : float
        Virtual acceleration held until the next step [rad / s^2].
    mpc : MPCStepResult
        The linear MPC's result (prediction, slack, solver status, iterations, time).
    """

    t: float
    v: float
    mpc: MPCStepResult


@dataclass(frozen=True, eq=False)
class IDMPCTable:
    """The numbers of the inner loop of :class:`IDMPC` (its ``table``; module docstring).

    The outer loop's numbers are ``IDMPC.mpc.table``, the allocation's
    ``IDMPC.allocator.table`` and the consistent model's series ``IDMPC.compiled.table``.

    Attributes
    ----------
    gamma : float
        Azimuth of the bending plane [rad].
    direction : ndarray, shape (2,), read-only
        ``(cos gamma, sin gamma)``: Q = Q_alpha e in (ux, uy) coordinates.
    m_tendons : float
        The tendon masses' term ``m_t r^2 sum cos^2(gamma - phi_i)`` of the planar M [kg m^2].
    kb : float
        Bending stiffness [N m / rad].
    beta : float
        Viscous damping [N m s / rad] (0 for the paper's printed model).
    printed_m, printed_c : ndarray, read-only
        The paper's printed polynomials M(a) [kg m^2] and C(a) [kg m^2 / rad], highest power
        first (used by the printed model variant).
    predicted : bool
        Linearise at the MPC's predicted state (``linearization = "predicted"``).
    """

    gamma: float
    direction: FloatArray
    m_tendons: float
    kb: float
    beta: float
    printed_m: FloatArray
    printed_c: FloatArray
    predicted: bool

    @cached_property
    def direction_xy(self) -> tuple[float, float]:
        """:attr:`direction` as two floats."""
        return float(self.direction[0]), float(self.direction[1])

    @cached_property
    def printed(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """:attr:`printed_m` and :attr:`printed_c` as tuples of floats."""
        return tuple(float(c) for c in self.printed_m), tuple(float(c) for c in self.printed_c)


class IDMPC:
    """Inverse-dynamics MPC for planar motion in the plane at azimuth ``gamma``.

    Parameters
    ----------
    model : WristParams
        The controller's model of the wrist (may differ from the real wrist).
    settings : IDMPCSettings
        Outer- and inner-loop settings.
    gamma : float
        Azimuth of the bending plane [rad] (0 ulnar, pi/2 flexion, pi radial, 3pi/2
        extension).
    """

    def __init__(self, model: WristParams, settings: IDMPCSettings, gamma: float = 0.0) -> None:
        self.model = model
        self.settings = settings
        self.gamma = float(gamma)
        self.Ts = settings.Ts
        ad, bd, c = double_integrator(settings.Ts)
        self.mpc = LinearMPC(ad, bd, c, settings.mpc_settings())
        self.allocator = TendonAllocator(model, settings.pretension)
        cos2 = float(np.sum(np.cos(gamma - np.asarray(model.tendons.angles)) ** 2))
        self.compiled = CompiledWrist(model) if model.variant == "consistent" else None
        pm, pc = paper_printed_polynomials(model, gamma)
        t = model.tendons
        self.table = IDMPCTable(
            gamma=float(gamma),
            direction=frozen_array((math.cos(gamma), math.sin(gamma))),
            m_tendons=t.mass * t.radius**2 * cos2,  # tendon masses in the planar M
            kb=float(model.stiffness),
            beta=float(damping_coefficient(model)) if model.variant == "consistent" else 0.0,
            printed_m=frozen_array(pm),
            printed_c=frozen_array(pc),
            predicted=settings.linearization == "predicted",
        )
        self.D = moment_arm(model, gamma)
        self._ref = np.zeros((settings.p, 2))
        self._y = np.zeros(2)
        self._in_place = bool(settings.preview)
        self._estimated = bool(settings.estimator)
        # preview: the inputs go straight into the MPC's step buffer (step_in_place)
        self._buf_ref = self.mpc.reference_buffer if self._in_place else self._ref
        self._buf_y = self._y
        if self._in_place:
            mpc = self.mpc
            self._buf_y = mpc.measurement_buffer if settings.estimator else mpc.state_buffer
        self._step_in_place = self.mpc.step_in_place
        self._allocate_xy = self.allocator.allocate_xy
        self._i_u0 = self.mpc.prediction_layout.u0.start
        cw = self.compiled
        self._radial = cw.radial if cw is not None and not model.gravity_on else None
        self.reset()

    def reset(self, alpha: float = 0.0, alpha_dot: float = 0.0) -> None:
        """Start again from rest-like conditions (MV 0, state (alpha, alpha')).

        Raises
        ------
        ConfigError
            For a state that is not finite or beyond the bending range
            (:func:`~softwrist.control.health.check_pose`); the state is then untouched.
        """
        check_pose("paper reset", np.array([alpha]), np.array([alpha_dot]))
        self.mpc.reset(x0=np.array([alpha_dot, alpha]), u_prev=np.zeros(1))
        self.v = 0.0
        self._pred0 = np.array([alpha_dot, alpha], dtype=float)

    def step(
        self,
        t: float,
        alpha: float,
        alpha_dot: float,
        alpha_ref: ArrayLike,
        alpha_dot_ref: ArrayLike,
    ) -> IDMPCStep:
        """Outer-loop update at time ``t`` [s].

        Parameters
        ----------
        alpha, alpha_dot : float
            Measured (or estimated) in-plane bending angle [rad] and rate [rad / s].
        alpha_ref, alpha_dot_ref : array_like, shape (p,) or scalar
            Reference at t + Ts .. t + p Ts (the preview) [rad, rad / s].
        """
        ref = self._buf_ref
        ref[:, 0] = alpha_dot_ref
        ref[:, 1] = alpha_ref
        y = self._buf_y
        y[0] = alpha_dot
        y[1] = alpha
        if self._in_place:
            res = self._step_in_place(self._estimated)
        else:  # no preview: the general path holds the first reference row
            res = self.mpc.step(y, ref) if self._estimated else self.mpc.step(None, ref, x=y)
        self.v = v = float(res.prediction[self._i_u0])
        self._pred0 = res.prediction  # x(k|k) = [alpha', alpha] leads the stacked predictions
        # Same as IDMPCStep(t, v, res) without the frozen __setattr__ per field (hot path).
        out = _new(IDMPCStep)
        d = out.__dict__
        d["t"], d["v"], d["mpc"] = t, v, res
        return out

    def generalized_force(self, alpha: float, alpha_dot: float, tau: float) -> float:
        """Inner loop: Q_alpha [N m] at ``tau`` [s] after the last outer step (module docstring)."""
        v, alpha, alpha_dot = self.v, float(alpha), float(alpha_dot)
        tab = self.table
        if tab.predicted:
            ad0, a0 = float(self._pred0[0]), float(self._pred0[1])
            alpha, alpha_dot = a0 + ad0 * tau + 0.5 * v * tau * tau, ad0 + v * tau
        radial = self._radial
        if radial is not None:  # the consistent model without gravity: the compiled series
            m, dm = radial(alpha)
            return (
                (m + tab.m_tendons) * v
                + 0.5 * dm * alpha_dot * alpha_dot
                + tab.kb * alpha
                + tab.beta * alpha_dot
            )
        if self.compiled is None and not self.model.gravity_on:
            m = c = 0.0
            printed_m, printed_c = tab.printed
            for k in printed_m:
                m = m * alpha + k
            for k in printed_c:
                c = c * alpha + k
            return m * v + c * alpha_dot**2 + tab.kb * alpha + tab.beta * alpha_dot
        t = planar_terms(self.model, alpha, self.gamma)
        return t.M * v + t.C * alpha_dot**2 + t.kb * alpha + t.beta * alpha_dot + t.G

    def tensions(self, alpha: float, alpha_dot: float, tau: float) -> Allocation:
        """Tendon tensions [N] for the in-plane state, ``tau`` [s] after the last outer step."""
        q = self.generalized_force(alpha, alpha_dot, tau)
        ex, ey = self.table.direction_xy
        return self._allocate_xy(q * ex, q * ey)
