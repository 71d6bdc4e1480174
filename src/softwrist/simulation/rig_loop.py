"""Closed loop of a 2-D controller on the realistic plant: camera, steppers, model mismatch.

The plant is the nonlinear wrist of the *plant's* parameters, state x = (ux, uy, ux', uy'),
integrated by classical RK4 with the fixed step ``rig.dt``. The controller
(:class:`~softwrist.control.command.Controller2D`) runs every ``controller.Ts`` with the newest
camera frame (:class:`~softwrist.simulation.rig.Camera`); its command is held until the next
step: tensions of an ideal source, or motor targets of the steppers, which then move with their
speed and acceleration limits in whole microsteps and pull series-elastic tendons
(:class:`~softwrist.simulation.rig.StepperBank`). With ``rig.sensor.rate_hz`` None the
controller gets the exact curvature at every step. The paper's planar ID-MPC
runs here through :class:`~softwrist.control.planar_adapter.PlanarAdapter`, as on the rig.

Which loop runs is the table's (:mod:`~softwrist.simulation.engines`), chosen here once: the
Python loop stepping the plant a step or many steps a call, or a compiled loop of an exported
C controller (:class:`~softwrist.export.compiled_rig.FusedRig` on the compiled CC plant,
:class:`~softwrist.export.twin_rig.TwinRig` on the MuJoCo twin), given the loop's
:class:`LoopPlan`, returning its rows; this module's Python loop is the reference it equals.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Protocol, cast, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from softwrist.control.command import Command, Controller2D, Frame, PathLike
from softwrist.control.rate_damping import GyroFed
from softwrist.errors import ConfigError
from softwrist.model.params import WristParams
from softwrist.simulation.closed_loop import tip_force_vector
from softwrist.simulation.divergence import divergence
from softwrist.simulation.engines import CompiledController, Engine, choose_engine
from softwrist.simulation.plant import CCPlant, Drive, Plant, TipForce
from softwrist.simulation.results import SimResult
from softwrist.simulation.rig import Camera, RigSettings, StepperBank
from softwrist.simulation.scenarios import Disturbance
from softwrist.simulation.sensors.config import SensorSet
from softwrist.simulation.sensors.gyro_feed import GyroFeed
from softwrist.simulation.sensors.imu_feed import ImuFeedback

__all__ = [
    "FusedLoop",
    "LoopOutput",
    "LoopPlan",
    "MultiStepPlant",
    "simulate_rig",
]

FloatArray = NDArray[np.float64]


@runtime_checkable
class MultiStepPlant(Plant, Protocol):
    """A :class:`~softwrist.simulation.plant.Plant` that also takes many fixed steps in one
    call (:class:`~softwrist.export.compiled_plant.CompiledCCPlant`)."""

    def step_many(
        self, k: int, n: int, dt: float, drive: Drive, bank: StepperBank | None = None
    ) -> tuple[int, bool]:
        """Steps k .. k + n - 1 of ``dt`` [s], each moving ``bank``'s motors first (if given,
        and then on their travel; else on ``drive``), without a tip force; stops after a
        step whose state has diverged. Returns the steps taken and whether it stopped so."""
        ...


@dataclass(frozen=True)
class LoopPlan:
    """The schedule of a run on the loop's step grid (steps of ``dt`` [s], 0 .. ``n``).

    Attributes
    ----------
    n : int
        The last step (its row is the run's last).
    every, log_every : int
        Controller and log periods [steps].
    report : int
        Progress period [steps] (0: no progress reports).
    push : tuple of int
        The steps lo <= k < hi that the tip pulse may act on (the plant's reference takes them).
    dt : float
        The step [s].
    """

    n: int
    every: int
    log_every: int
    report: int
    push: tuple[int, int]
    dt: float


@dataclass(frozen=True)
class LoopOutput:
    """What a fused loop returns: the logged rows as :func:`_row` writes them (rows, 12 + N_t),
    the outer steps (m, 5: t, solve time, slack, iterations, ok) and the stop (time [s],
    reason) of a diverged run (None: it ran to the end)."""

    rows: FloatArray
    steps: FloatArray
    stop: tuple[float, str] | None


class FusedLoop(Protocol):
    """A whole run of the loop in compiled code."""

    def run(
        self,
        path: PathLike,
        plan: LoopPlan,
        push: TipForce | None,
        progress: Callable[[float], None] | None = None,
    ) -> LoopOutput:
        """The run of ``plan`` on ``path`` (``push``: the pulse of the steps ``plan.push``)."""
        ...


def _tip_force(disturbance: Disturbance | None) -> TipForce | None:
    """The disturbance pulse as a follower tip force of time and bending (None: no pulse)."""
    if disturbance is None:
        return None
    d = disturbance

    def force(t: float, u: FloatArray) -> FloatArray | None:
        if d.start <= t < d.start + d.duration:
            return tip_force_vector(u, d.magnitude, d.direction)
        return None

    return force


def simulate_rig(
    plant: WristParams | Plant,
    controller: Controller2D,
    path: PathLike,
    rig: RigSettings,
    duration: float,
    disturbance: Disturbance | None = None,
    log_rate_hz: float = 1000.0,
    motion_start: float = 0.0,
    progress: Callable[[float], None] | None = None,
    imus: SensorSet | None = None,
    model: WristParams | None = None,
) -> SimResult:
    """Run ``controller`` on ``plant`` with the actuation and camera of ``rig``.

    Parameters
    ----------
    plant : WristParams or Plant
        The true wrist (it may differ from the controller's model): a :class:`Plant`, or
        the parameters of the constant-curvature one (:class:`~.plant.CCPlant`).
    controller : Controller2D
        A 2-D controller (the paper's planar one through
        :class:`~softwrist.control.planar_adapter.PlanarAdapter`).
    path : PathLike
        Reference u_ref(t) (for example :class:`~softwrist.control.paths.LinePath`).
    rig : RigSettings
        Actuation, camera and integration step.
    duration : float
        Length of the run [s].
    disturbance : Disturbance or None
        Tip force pulse.
    log_rate_hz : float
        Rate of the logged grid [Hz] (a divisor of 1 / rig.dt).
    motion_start : float
        Start of the reference move [s] (for the metrics).
    progress : callable or None
        Called with the simulated time [s] every 0.1 s of it (a progress bar).
    imus : SensorSet or None
        Onboard IMUs whose gyros are measured before every controller step and handed to a
        controller that takes them (:class:`~softwrist.control.rate_damping.GyroFed` with
        ``wants_gyro``; :class:`~softwrist.simulation.sensors.gyro_feed.GyroFeed`); with
        ``rig.feedback`` "imu" also the source of the controller's measurement
        (:class:`~softwrist.simulation.sensors.imu_feed.ImuFeedback`; None: the default set).
    model : WristParams or None
        The controller's model, which the proprioceptive estimator of ``rig.feedback`` "imu"
        runs on (None: the plant's parameters).

    Returns
    -------
    SimResult
        ``alpha`` is the plant's true angle; ``alpha_meas`` the last camera frame's,
        ``alpha_est`` the controller's estimate; ``alpha_ref`` = |u_ref|. A run that diverges
        (:func:`~softwrist.simulation.divergence.divergence`) stops there and is marked.

    Raises
    ------
    ConfigError
        For a duration that is not positive, or IMU feedback without what it reads
        (:class:`~softwrist.simulation.sensors.imu_feed.ImuFeedback`).
    """
    if not duration > 0:
        raise ConfigError(f"duration = {duration!r} s must be > 0")
    cc = CCPlant(plant) if isinstance(plant, WristParams) else plant
    cc.reset()
    params = cc.params
    bank = None
    if rig.actuation.mode == "stepper":
        bank = StepperBank(rig.actuation, params.tendons.count)
    push = _tip_force(disturbance)
    camera = Camera(rig.sensor) if rig.sensor.rate_hz is not None else None
    dt = rig.dt
    every = max(round(controller.Ts / dt), 1)
    log_every = max(round(1.0 / (log_rate_hz * dt)), 1)
    n = round(duration / dt)
    report_every = max(round(0.1 / dt), 1) if progress is not None else n + 1
    controller.reset(path)
    wants = isinstance(controller, GyroFed) and controller.wants_gyro
    gyro = imus is not None and wants
    feed = GyroFeed(cc, imus) if gyro and imus is not None else None
    imu = None
    if rig.feedback == "imu":
        feed = GyroFeed(cc, imus or SensorSet())
        imu = ImuFeedback(feed, model or params, rig, bank, every * dt)
    engine, fused = _engine(cc, controller, rig, gyro or imu is not None)
    if fused is not None:
        plan = LoopPlan(n, every, log_every, report_every if progress is not None else 0,
                        _push_window(disturbance, dt, n), dt)  # fmt: skip
        out = fused.run(path, plan, push, progress)  # a compiled path: nothing pushed into it
        ref = path(out.rows[:, 0])[:2] if len(out.rows) else (np.zeros((0, 2)),) * 2
        return _finish(out.rows, out.steps, out.stop, ref, params, disturbance, motion_start)
    x = cc.state()
    rows: list[list[float]] = []
    steps: list[tuple[float, float, float, int, bool]] = []
    cmd: Command | None = None
    drive = Drive(tensions=(0.0,) * params.tendons.count)
    stop: tuple[float, str] | None = None
    multi = engine.steps == "step_many"
    refs: list[tuple[FloatArray, FloatArray]] = []  # the reference as it was at each step
    k = 0
    while True:
        t = k * dt
        if camera is not None and camera.due(t):
            camera.expose(t, x[:2].copy())
        if k % every == 0:
            frame = _measure(t, x, drive, camera, feed, imu, controller if wants else None)
            first = cmd is None
            cmd = controller.update(t, frame)
            drive = _apply(bank, cmd, first) or drive
            logged = np.arange(-(-k // log_every) * log_every, min(k + every, n + 1), log_every)
            if logged.size:  # the rows up to the next step: this step's reference
                refs.append(path(logged * dt)[:2])
            if cmd.mpc is not None:
                m = cmd.mpc
                steps.append((t, m.solve_time_s, m.eps, m.iterations, m.ok))
        if k % log_every == 0:
            assert cmd is not None
            rows.append(_row(t, x, cmd, cc.tensions(drive), camera))
        if progress is not None and k % report_every == 0:
            progress(t)
        if k == n:
            break
        m_steps = _next_event(k, n, (every, log_every, report_every), camera, dt) - k
        pushed = _pushed(disturbance, k * dt, (k + m_steps) * dt)
        if pushed:
            m_steps = 1
        if multi and not pushed:  # the plant checks every step's state
            done, ended = cc.step_many(k, m_steps, dt, drive, bank)  # type: ignore[attr-defined]
            drive = bank.drive if bank is not None else drive
        else:
            done, drive, ended = _steps(cc, k, m_steps, dt, drive, bank, push if pushed else None)
        k += done
        x = cc.state()
        why = divergence(x) if ended else None
        if why is not None:
            stop = ((k - 1) * dt + dt, why)
            break
    s = np.asarray(steps, dtype=float).reshape(-1, 5)
    r = np.asarray(rows)
    ur, udr = (np.concatenate([x[j] for x in refs])[: len(r)] for j in (0, 1))
    return _finish(r, s, stop, (ur, udr), params, disturbance, motion_start)


def _measure(
    t: float,
    x: FloatArray,
    drive: Drive,
    camera: Camera | None,
    feed: GyroFeed | None,
    imu: ImuFeedback | None,
    gyro_fed: Controller2D | None,
) -> Frame | None:
    """The measurement the controller is given at time ``t`` [s], the one place that picks its
    source: the proprioceptive estimate (``imu``; the camera's frames are still received, for
    the log, and dropped), else the newest camera frame, else the exact bending of the state
    ``x``. The gyros of the same sample go to a controller that takes them (``gyro_fed``)."""
    frame = camera.receive(t) if camera is not None else Frame(t, x[:2].copy())
    gyros: tuple[FloatArray, FloatArray | None] | None = None
    if imu is not None:
        frame, gh, gb = imu.read(t, drive)
        gyros = (gh, gb)
    elif feed is not None:
        gyros = feed.read(t, drive)
    if gyro_fed is not None and gyros is not None:
        gyro_fed.gyro(*gyros)  # type: ignore[attr-defined]
    return frame


def _engine(
    plant: Plant, controller: Controller2D, rig: RigSettings, gyro: bool = False
) -> tuple[Engine, FusedLoop | None]:
    """The engine of the run (:func:`~softwrist.simulation.engines.choose_engine`; ``gyro``:
    one that feeds the controller the gyros) and, for a compiled one, its loop (a compiled
    row whose controller has no loop for the plant is passed over for the next row)."""
    skip: tuple[Engine, ...] = ()
    while True:
        engine = choose_engine(plant, controller, rig, skip, gyro=gyro)
        if engine.loop != "compiled":
            return engine, None
        assert isinstance(controller, CompiledController)
        loop = controller.compiled_loop(plant, rig)
        if loop is not None:
            return engine, cast(FusedLoop, loop)
        skip += (engine,)


def _finish(
    rows: FloatArray,
    steps: FloatArray,
    stop: tuple[float, str] | None,
    ref: tuple[FloatArray, FloatArray],
    params: WristParams,
    disturbance: Disturbance | None,
    motion_start: float,
) -> SimResult:
    """The result of the logged rows, the reference u_ref, u_ref' (rows, 2) at their times
    [rad, rad/s] and the outer steps, marked diverged at ``stop``."""
    result = _result(rows, steps, ref, params, disturbance, motion_start)
    if stop is None:
        return result
    return replace(result, diverged_at=stop[0], divergence=stop[1])


def _push_window(d: Disturbance | None, dt: float, n: int) -> tuple[int, int]:
    """The steps lo <= k < hi of ``dt`` [s] on which the pulse may act (:func:`_pushed` of
    each step alone); (0, 0) without a pulse."""
    if d is None:
        return 0, 0
    lo = max(int(d.start / dt) - 2, 0)
    while lo <= n and not _pushed(d, lo * dt, (lo + 1) * dt):
        lo += 1
    hi = lo
    while hi <= n and _pushed(d, hi * dt, (hi + 1) * dt):
        hi += 1
    return lo, hi


def _next_event(
    k: int, n: int, periods: tuple[int, int, int], camera: Camera | None, dt: float
) -> int:
    """The first step after ``k`` at which the loop has something to do: a controller update,
    a logged row, a progress report (``periods`` [steps]), a camera exposure, or the end
    ``n``."""
    a, b, c = periods
    end = min(n, (k // a + 1) * a, (k // b + 1) * b, (k // c + 1) * c)
    if camera is not None:
        j = k + 1
        while j < end and not camera.due(j * dt):
            j += 1
        end = j
    return end


def _pushed(d: Disturbance | None, t0: float, t1: float) -> bool:
    """True when the pulse may act at some time of [t0, t1] [s] (the RK4 stages of the steps
    between; a nanosecond of margin for the rounding of the stage times)."""
    return d is not None and t1 + 1e-9 >= d.start and t0 - 1e-9 < d.start + d.duration


def _steps(
    cc: Plant,
    k: int,
    n: int,
    dt: float,
    drive: Drive,
    bank: StepperBank | None,
    push: TipForce | None,
) -> tuple[int, Drive, bool]:
    """Steps k .. k + n - 1: the motors move, then the plant steps on their drive. Returns
    the steps taken, the drive now, and whether the state of the last step has diverged
    (the steps stop there)."""
    for j in range(k, k + n):
        if bank is not None:
            bank.advance(dt)
            drive = bank.drive
        cc.step(j * dt, dt, drive, push)
        if divergence(cc.state()) is not None:
            return j - k + 1, drive, True
    return n, drive, False


def _apply(bank: StepperBank | None, cmd: Command, first: bool) -> Drive | None:
    """Hand a command to the actuators: the ideal source's new drive, or None (the motors'
    targets move; their drive follows as they do)."""
    if bank is None:
        return Drive(tensions=tuple(float(f) for f in cmd.tensions))
    if first:
        bank.reset(cmd.travel)
    bank.command(cmd.travel)
    return bank.drive if first else None


def _row(
    t: float, x: FloatArray, cmd: Command, tensions: list[float], cam: Camera | None
) -> list[float]:
    """t, alpha, alpha', gamma, ux, uy, (ref: filled later) 0, 0, alpha_meas, alpha_est, vx,
    vy, tensions."""
    a = math.hypot(x[0], x[1])
    ad = (x[0] * x[2] + x[1] * x[3]) / a if a > 0 else math.hypot(x[2], x[3])
    am = math.hypot(*cam.last.u) if cam is not None and cam.last is not None else a
    if cam is not None and cam.last is None:
        am = math.nan
    return [t, a, ad, math.atan2(x[1], x[0]), x[0], x[1], 0.0, 0.0, am,
            math.hypot(*cmd.u_est), float(cmd.v[0]), float(cmd.v[1]), *tensions]  # fmt: skip


def _result(
    r: FloatArray,
    s: FloatArray,
    ref: tuple[FloatArray, FloatArray],
    plant: WristParams,
    disturbance: Disturbance | None,
    motion_start: float,
) -> SimResult:
    ur, udr = ref
    ar = np.hypot(ur[:, 0], ur[:, 1])
    safe = np.where(ar > 0, ar, 1.0)
    r[:, 6] = ar
    r[:, 7] = np.where(ar > 0, np.sum(ur * udr, axis=1) / safe, 0.0)
    e = np.where((ar > 0)[:, None], ur / safe[:, None], np.array([1.0, 0.0]))
    r[:, 10] = np.sum(r[:, 10:12] * e, axis=1)
    r = np.delete(r, 11, axis=1)
    n_t = plant.tendons.count
    tip = np.zeros(r.shape[0])
    if disturbance is not None:
        on = (r[:, 0] >= disturbance.start) & (r[:, 0] < disturbance.start + disturbance.duration)
        tip[on] = abs(disturbance.magnitude)
    return SimResult(
        t=r[:, 0], alpha=r[:, 1], alpha_dot=r[:, 2], gamma=r[:, 3], ux=r[:, 4], uy=r[:, 5],
        alpha_ref=r[:, 6], alpha_dot_ref=r[:, 7], alpha_meas=r[:, 8], alpha_est=r[:, 9],
        v=r[:, 10], tensions=r[:, 11 : 11 + n_t], tendon_labels=plant.tendons.labels,
        tip_force=tip, step_t=s[:, 0], step_solve_time_s=s[:, 1], step_slack=s[:, 2],
        step_iterations=s[:, 3].astype(np.int64), step_ok=s[:, 4].astype(bool),
        disturbance_start=disturbance.start if disturbance else None, motion_start=motion_start,
        ux_ref=ur[:, 0], uy_ref=ur[:, 1],
    )  # fmt: skip
