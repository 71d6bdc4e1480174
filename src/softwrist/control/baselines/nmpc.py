"""Nonlinear MPC of both bending angles with CasADi and IPOPT (the ``nmpc`` extra).

Every ``Ts_mpc`` (20 Hz) the controller solves, from the Kalman estimate x0 = (u_hat, u_hat'),

    min  sum_{k=1..N} |r_k - u_k|^2 + w_rate^2 |(Q_k - Q_{k-1}) / kb|^2
    s.t. x_{k+1} = RK4^n(x_k, Q_k)  (multiple shooting, n substeps per interval),
         |Q_k,j| <= Q_max,

over N intervals of the full nonlinear model

    M(u) u'' + c(u, u') + kb u + beta u' = Q + K_t (r(t) - u)

(the last term only on series-elastic tendons anchored at the reference, as every baseline's
tendons are; M(u) = w I + (m - w) e e^T + S from the compiled series of m, w; c from the
kinetic energy by automatic differentiation, c = d(M u')/du u' - grad_u(u'^T M u') / 2). The
first torque is held (zero order) until the next solve and allocated at 1 kHz; IPOPT is warm
started from the previous primal-dual solution. Gravity is not modelled (``gravity_on``
models are refused). Gains: the rate weight ``w_rate`` [-].
"""

from __future__ import annotations

import importlib
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from softwrist.control.baselines.common import BaselineRig
from softwrist.control.baselines.feedback import Reference3, StateFeedbackBaseline
from softwrist.errors import ConfigError
from softwrist.model.params import WristParams, check_range

__all__ = ["NMPC", "NMPCSettings", "NMPCStep"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class NMPCSettings:
    """Settings of :class:`NMPC`: period ``Ts_mpc`` [s], ``horizon`` N, ``substeps`` n per
    interval and the torque-rate weight ``w_rate`` [-]."""

    Ts_mpc: float = 0.05
    horizon: int = 6
    substeps: int = 8
    w_rate: float = 0.1

    def __post_init__(self) -> None:
        check_range("nmpc.Ts_mpc", self.Ts_mpc, 0.0, 1.0, low_open=True, unit="s")
        check_range("nmpc.horizon", self.horizon, 1, 100)
        check_range("nmpc.substeps", self.substeps, 1, 100)
        check_range("nmpc.w_rate", self.w_rate, 0.0, 1e3)


@dataclass(frozen=True)
class NMPCStep:
    """One NMPC solve: wall time [s], IPOPT iterations, success, slack (always 0)."""

    solve_time_s: float
    iterations: int
    ok: bool
    eps: float = 0.0


def _casadi() -> Any:
    try:
        return importlib.import_module("casadi")
    except ImportError as exc:
        raise ConfigError("the nmpc baseline needs CasADi: pip install 'softwrist[nmpc]'") from exc


def _series(ca: Any, coeffs: FloatArray, x2: Any) -> Any:
    out = 0.0
    for c in coeffs[::-1]:
        out = out * x2 + float(c)
    return out


class NMPC(StateFeedbackBaseline):
    """CasADi/IPOPT nonlinear MPC (module docstring).

    Parameters
    ----------
    model : WristParams
        The controller's model (``gravity_on`` False).
    rig : BaselineRig
        Loop and actuation numbers.
    settings : NMPCSettings
        Period, horizon, substeps, rate weight.

    Raises
    ------
    ConfigError
        Without CasADi, for a model with gravity, or a period not a multiple of ``rig.Ts``.
    """

    def __init__(
        self, model: WristParams, rig: BaselineRig, settings: NMPCSettings | None = None
    ) -> None:
        super().__init__(model, rig)
        self.settings = s = settings or NMPCSettings()
        if model.gravity_on:
            raise ConfigError("the nmpc baseline does not model gravity (wrist.gravity_on)")
        ratio = s.Ts_mpc / rig.Ts
        if abs(ratio - round(ratio)) > 1e-9:
            raise ConfigError(f"nmpc.Ts_mpc = {s.Ts_mpc:g} s is not a multiple of Ts = {rig.Ts:g}")
        self.ca = _casadi()
        self._build()
        b = np.abs(self.act.B).sum(axis=1)
        self.q_max = float(b.min()) * (self.act.f_max - rig.pretension) / 2.0

    def _dynamics(self) -> Any:
        ca, cw = self.ca, self.act.cw
        cm, cwc = cw.coefficients
        d = (cm - cwc)[1:]  # (m - w) / a^2 as a series in a^2 (m(0) = w(0))
        s11, s12, s22 = cw.sliding
        x = ca.SX.sym("x", 4)
        q = ca.SX.sym("q", 2)
        ra = ca.SX.sym("ra", 2)
        u, ud = x[:2], x[2:]
        x2 = ca.dot(u, u)
        w = _series(ca, cwc, x2)
        dm = _series(ca, d, x2)
        M = w * ca.SX.eye(2) + dm * (u @ u.T) + ca.SX(np.array([[s11, s12], [s12, s22]]))
        c = ca.jacobian(M @ ud, u) @ ud - 0.5 * ca.gradient(ca.bilin(M, ud, ud), u)
        k_t = ca.DM(self.act.K_t) if self.rig.stepper else ca.DM.zeros(2, 2)
        rhs = q + k_t @ (ra - u) - c - cw.kb * u - cw.beta * ud
        acc = ca.solve(M, rhs)
        return ca.Function("f", [x, q, ra], [ca.vertcat(ud, acc)])

    def _build(self) -> None:
        ca, s = self.ca, self.settings
        f = self._dynamics()
        n, h = s.substeps, s.Ts_mpc / s.substeps
        x, q = ca.SX.sym("x", 4), ca.SX.sym("q", 2)
        ra = ca.SX.sym("ra", 2, n)
        xk = x
        for i in range(n):
            k1 = f(xk, q, ra[:, i])
            k2 = f(xk + h / 2 * k1, q, ra[:, i])
            k3 = f(xk + h / 2 * k2, q, ra[:, i])
            k4 = f(xk + h * k3, q, ra[:, i])
            xk = xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        step = ca.Function("step", [x, q, ra], [xk])
        N = s.horizon
        X, U = ca.MX.sym("X", 4, N + 1), ca.MX.sym("U", 2, N)
        P = ca.MX.sym("P", 4 + 2 + 2 * N + 2 * n * N)  # x0, Q_prev, r_1..N, anchors
        ref = ca.reshape(P[6 : 6 + 2 * N], 2, N)
        anchors = ca.reshape(P[6 + 2 * N :], 2, n * N)
        g = [X[:, 0] - P[:4]]
        for k in range(N):
            g.append(X[:, k + 1] - step(X[:, k], U[:, k], anchors[:, k * n : (k + 1) * n]))
        du = ca.horzcat(U[:, 0] - P[4:6], U[:, 1:] - U[:, :-1]) / self.act.cw.kb
        J = ca.sumsqr(ref - X[:2, 1:]) + s.w_rate**2 * ca.sumsqr(du)
        nlp = {"x": ca.vertcat(ca.vec(X), ca.vec(U)), "f": J, "g": ca.vertcat(*g), "p": P}
        opts = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False,
                "ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-5,
                "ipopt.warm_start_bound_push": 1e-9, "ipopt.warm_start_mult_bound_push": 1e-9,
                "ipopt.warm_start_slack_bound_push": 1e-9, "ipopt.max_iter": 30}  # fmt: skip
        self.solver = ca.nlpsol("baseline_nmpc", "ipopt", nlp, opts)
        self._nx, self._ng = 4 * (N + 1), 4 * (N + 1)

    def reset_law(self) -> None:
        """Cold start: no previous solution, zero held torque, solve at the next step."""
        nw = self._nx + 2 * self.settings.horizon
        self._w0, self._lam_x, self._lam_g = np.zeros(nw), np.zeros(nw), np.zeros(self._ng)
        self._q = np.zeros(2)
        self._v = np.zeros(2)
        self._next = 0.0

    def _solve(self, t: float, u: FloatArray, ud: FloatArray) -> None:
        assert self._path is not None
        s = self.settings
        N, n = s.horizon, s.substeps
        r = self._path(t + s.Ts_mpc * np.arange(1, N + 1))[0]
        anchors = self._path(t + s.Ts_mpc / n * np.arange(N * n))[0]
        par = np.concatenate((u, ud, self._q, r.ravel(), anchors.ravel()))
        lbx = np.full(self._w0.size, -np.inf)
        ubx = np.full(self._w0.size, np.inf)
        lbx[self._nx :], ubx[self._nx :] = -self.q_max, self.q_max
        # the model's series hold for |a| < 2 rad: keep the iterates in the workspace
        lbx[: self._nx] = np.tile([-1.6, -1.6, -200.0, -200.0], s.horizon + 1)
        ubx[: self._nx] = -lbx[: self._nx]
        t0 = time.perf_counter()
        sol = self.solver(x0=self._w0, lam_x0=self._lam_x, lam_g0=self._lam_g, p=par,
                          lbx=lbx, ubx=ubx, lbg=0.0, ubg=0.0)  # fmt: skip
        elapsed = time.perf_counter() - t0
        stats = self.solver.stats()
        w = sol["x"].full().ravel()
        self._w0, self._lam_x = w, sol["lam_x"].full().ravel()
        self._lam_g = sol["lam_g"].full().ravel()
        xs = w[: self._nx].reshape(N + 1, 4)
        self._q = w[self._nx : self._nx + 2].copy()
        self._v = (xs[1, 2:] - xs[0, 2:]) / s.Ts_mpc
        ok = bool(stats["success"]) and all(math.isfinite(v) for v in self._q)
        if not ok:
            self._q = self.act.static_torque(u)
        self.last_step = NMPCStep(elapsed, int(stats["iter_count"]), ok)

    def law(
        self, t: float, u: FloatArray, ud: FloatArray, ref: Reference3
    ) -> tuple[FloatArray, FloatArray]:
        """The held first torque of the last solve (a new solve every ``Ts_mpc``)."""
        if t >= self._next - 1e-12:
            self._solve(t, u, ud)
            self._next = t + self.settings.Ts_mpc
        return self._q, self._v
