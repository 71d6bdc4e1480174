"""The paper's simulation study: its ID-MPC on the full 2-DOF wrist, as Simulink ran it.

The plant is the nonlinear model in curvature coordinates, state x = (ux, uy, ux', uy'),
integrated by an error-controlled Dormand-Prince 8(5,3) method (rtol 1e-10) between
breakpoints: the controller's samples (zero-order hold of its outer-loop output), the sensor's
samples and the edges of the disturbance pulse. The controller's inner loop (feedback
linearisation and tendon allocation) is evaluated inside the integrator's right-hand side, as
Simulink would, from the latest measurement (continuous and exact by default).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from softwrist.control.allocation import Allocation
from softwrist.control.inverse_dynamics import IDMPC
from softwrist.errors import SolverError
from softwrist.model.params import WristParams
from softwrist.simulation.divergence import divergence
from softwrist.simulation.plant import CCPlant
from softwrist.simulation.results import SimResult
from softwrist.simulation.scenarios import Scenario

__all__ = ["simulate", "tip_force_vector"]

FloatArray = NDArray[np.float64]


def tip_force_vector(u: FloatArray, magnitude: float, direction: str) -> FloatArray:
    """Tip force [N], shape (3,): in the bending plane perpendicular to the tip tangent
    (towards larger alpha), or normal to the bending plane."""
    a = math.hypot(u[0], u[1])
    e = u / a if a > 0 else np.array([1.0, 0.0])
    if direction == "out-of-plane":
        return magnitude * np.array([-e[1], e[0], 0.0])
    return magnitude * np.array([math.cos(a) * e[0], math.cos(a) * e[1], -math.sin(a)])


@dataclass
class _Sensor:
    """Sampled measurement with latency, noise and dropout (in-plane alpha, alpha')."""

    scenario: Scenario
    rng: np.random.Generator
    samples: list[tuple[float, float, float]] = field(default_factory=list)
    held: tuple[float, float] = (0.0, 0.0)

    def sample(self, t: float, alpha: float) -> None:
        s = self.scenario.sensor
        if self.samples and self.rng.random() < s.dropout:
            return
        self.samples.append(
            (
                t + s.latency_s,
                t,
                alpha + self.rng.normal(0.0, s.noise_std) if s.noise_std else alpha,
            )
        )

    def latest(self, t: float) -> tuple[float, float]:
        ready = [x for x in self.samples if x[0] <= t + 1e-12]
        if not ready:
            return self.held
        a = ready[-1][2]
        rate = 0.0
        if len(ready) >= 2:
            rate = (ready[-1][2] - ready[-2][2]) / (ready[-1][1] - ready[-2][1])
        self.held = (a, rate)
        return self.held


def _breakpoints(scenario: Scenario, ts: float) -> FloatArray:
    pts = list(np.arange(0.0, scenario.duration, ts))
    if scenario.sensor.rate_hz is not None:
        pts += list(np.arange(0.0, scenario.duration, 1.0 / scenario.sensor.rate_hz))
        pts += [p + scenario.sensor.latency_s for p in pts]
    d = scenario.disturbance
    if d is not None:
        pts += [d.start, d.start + d.duration]
    grid = np.unique(np.round(np.asarray([*pts, scenario.duration]), 12))
    return grid[(grid >= 0) & (grid <= scenario.duration)]


@dataclass
class _Log:
    rows: list[list[float]] = field(default_factory=list)
    steps: list[tuple[float, float, float, int, bool]] = field(default_factory=list)
    unreachable: int = 0


class _Runner:
    def __init__(self, plant: CCPlant, ctrl: IDMPC, sc: Scenario) -> None:
        self.plant = plant
        self.ctrl = ctrl
        self.sc = sc
        self.ex = (math.cos(ctrl.gamma), math.sin(ctrl.gamma))
        self.sensor = _Sensor(sc, np.random.default_rng(sc.sensor.seed))
        self.t_step = 0.0
        self.meas: tuple[float, float] = (0.0, 0.0)
        self.force_on = False
        self.ctrl_v = 0.0
        self.log = _Log()

    def inplane(self, x: FloatArray) -> tuple[float, float]:
        ex, ey = self.ex
        return ex * x[0] + ey * x[1], ex * x[2] + ey * x[3]

    def measured(self, x: FloatArray) -> tuple[float, float]:
        return self.inplane(x) if self.sc.sensor.exact else self.meas

    def tip_force(self, t: float, u: FloatArray) -> FloatArray | None:
        """The disturbance while it is on (the segment's flag), as a follower force [N]."""
        d = self.sc.disturbance
        if not self.force_on or d is None:
            return None
        return tip_force_vector(u, d.magnitude, d.direction)

    def forces(self, t: float, x: FloatArray) -> tuple[Allocation, FloatArray | None]:
        a, ad = self.measured(x)
        alloc = self.ctrl.tensions(a, ad, t - self.t_step)
        return alloc, self.tip_force(t, x[:2])

    def rhs(self, t: float, x: FloatArray) -> FloatArray:
        alloc, _ = self.forces(t, x)
        return self.plant.derivative(t, x, alloc.tensions.tolist(), self.tip_force)

    def record(self, t: float, x: FloatArray) -> None:
        alloc, f = self.forces(t, x)
        if not alloc.reachable:
            self.log.unreachable += 1
        a = math.hypot(x[0], x[1])
        ad = (x[0] * x[2] + x[1] * x[3]) / a if a > 0 else self.inplane(x)[1]
        am = self.measured(x)[0]
        fm = 0.0 if f is None else math.sqrt(float(f @ f))
        # the reference columns (6, 7) are filled in vectorised at the end
        row = [t, a, ad, math.atan2(x[1], x[0]), x[0], x[1], 0.0, 0.0, am, am, self.ctrl_v]
        self.log.rows.append([*row, *alloc.tensions, fm])

    def outer_step(self, t: float, x: FloatArray) -> None:
        a, ad = self.measured(x)
        p = getattr(getattr(self.ctrl, "settings", None), "p", 10)
        future = t + self.ctrl.Ts * np.arange(1, p + 1)
        ref, dref = self.sc.reference(future)
        step = self.ctrl.step(t, a, ad, ref, dref)
        self.ctrl_v = step.v
        self.t_step = t
        m = step.mpc
        self.log.steps.append(
            (
                t,
                getattr(m, "solve_time_s", 0.0),
                getattr(m, "eps", 0.0),
                getattr(m, "iterations", 0),
                bool(getattr(m, "ok", True)),
            )
        )


def _integrate(
    rhs: Callable[[float, FloatArray], FloatArray],
    t0: float,
    t1: float,
    x: FloatArray,
    t_eval: FloatArray,
) -> FloatArray:
    """States at ``t_eval`` (which ends at ``t1``), shape (4, len(t_eval))."""
    sol = solve_ivp(rhs, (t0, t1), x, method="DOP853", rtol=1e-10, atol=1e-12, t_eval=t_eval)
    if not sol.success:
        raise SolverError(f"plant integration failed at t = {sol.t[-1]:.6g} s: {sol.message}")
    return np.asarray(sol.y, dtype=float)


def simulate(
    plant: WristParams,
    controller: IDMPC,
    scenario: Scenario,
    progress: Callable[[float], None] | None = None,
) -> SimResult:
    """Run ``controller`` on the wrist ``plant`` through ``scenario``.

    Parameters
    ----------
    plant : WristParams
        The simulated (true) wrist; it may differ from the controller's model.
    controller : IDMPC
        The paper's ID-MPC (:class:`~softwrist.control.inverse_dynamics.IDMPC`): its outer
        step and its inner loop, which this simulator evaluates in continuous time. Every
        other loop steps controllers through the one contract,
        :class:`~softwrist.control.command.Controller2D`.
    scenario : Scenario
        Reference, duration, disturbance and sensor.
    progress : callable or None
        Called with the simulated time [s] at every breakpoint (a progress bar).

    Returns
    -------
    SimResult
        Logged on a uniform grid at ``scenario.log_rate_hz``. A run that diverges
        (:func:`~softwrist.simulation.divergence.divergence`) stops there and is marked.
    """
    run = _Runner(CCPlant(plant), controller, scenario)
    controller.reset(0.0, 0.0)
    dt = 1.0 / scenario.log_rate_hz
    t_log = np.arange(0.0, scenario.duration + dt / 2, dt)
    ts = controller.Ts
    bps = _breakpoints(scenario, ts)
    x = np.zeros(4)
    next_step = 0.0
    for t0, t1 in itertools.pairwise(bps):
        run.force_on = scenario.disturbance is not None and (
            scenario.disturbance.start
            <= t0
            < scenario.disturbance.start + scenario.disturbance.duration
        )
        if scenario.sensor.rate_hz is not None:
            period = 1.0 / scenario.sensor.rate_hz
            if abs(t0 / period - round(t0 / period)) < 1e-9:
                run.sensor.sample(t0, run.inplane(x)[0])
            run.meas = run.sensor.latest(t0)
        if t0 >= next_step - 1e-12:
            run.outer_step(t0, x)
            next_step = t0 + ts
        inside = t_log[(t_log >= t0 - 1e-12) & (t_log < t1 - 1e-12)]
        if inside.size and inside[0] < t0:
            inside[0] = t0
        ys = _integrate(run.rhs, t0, t1, x, np.append(inside, t1))
        for k, tk in enumerate(inside):
            why = divergence(ys[:, k])
            if why is not None:
                return replace(_result(run, scenario), diverged_at=float(tk), divergence=why)
            run.record(float(tk), ys[:, k])
        x = np.asarray(ys[:, -1])
        if progress is not None:
            progress(t1)
        why = divergence(x)
        if why is not None:
            return replace(_result(run, scenario), diverged_at=float(t1), divergence=why)
    if len(run.log.rows) < t_log.size:
        run.record(float(t_log[-1]), x)
    return _result(run, scenario)


def _result(run: _Runner, sc: Scenario) -> SimResult:
    rows = np.asarray(run.log.rows)
    rows[:, 6], rows[:, 7] = sc.reference(rows[:, 0])
    steps = np.asarray(run.log.steps, dtype=object)
    n_t = run.plant.params.tendons.count
    return SimResult(
        t=rows[:, 0], alpha=rows[:, 1], alpha_dot=rows[:, 2], gamma=rows[:, 3],
        ux=rows[:, 4], uy=rows[:, 5], alpha_ref=rows[:, 6], alpha_dot_ref=rows[:, 7],
        alpha_meas=rows[:, 8], alpha_est=rows[:, 9], v=rows[:, 10],
        tensions=rows[:, 11 : 11 + n_t], tendon_labels=run.plant.params.tendons.labels,
        tip_force=rows[:, 11 + n_t],
        step_t=steps[:, 0].astype(float), step_solve_time_s=steps[:, 1].astype(float),
        step_slack=steps[:, 2].astype(float), step_iterations=steps[:, 3].astype(np.int64),
        step_ok=steps[:, 4].astype(bool), unreachable=run.log.unreachable,
        disturbance_start=sc.disturbance.start if sc.disturbance else None,
        motion_start=sc.reference.t0, ux_ref=rows[:, 6] * math.cos(sc.gamma),
        uy_ref=rows[:, 6] * math.sin(sc.gamma),
    )  # fmt: skip
