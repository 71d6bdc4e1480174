"""A robust ID-MPC of both bending angles for the real wrist (camera, steppers, model error).

Structure (``docs/controller.md`` explains the choices):

1. Outer loop every ``Ts_mpc`` of the measured time: one linear MPC per curvature axis on the
   double integrator u'' = v (the paper's ID-MPC model, x = [u', u]) with reference preview
   (of a live reference, :func:`~softwrist.control.live_preview.is_live`, its present pose
   held). It runs on its own predicted state (the plan u_p, u_p' is continuous), so the plan is a
   smooth, constrained version of the reference; between steps the plan is the MPC's
   predicted trajectory, evaluated at the time a cycle really runs (``docs/timing.md``).
   Each step is solved one MPC period ahead of its instant (at the end of the update at the
   instant before, from the plan there and the preview of its own instant; the reset solves
   the first), so no update solves the MPC of its own instant, as in the exported C
   (``docs/export.md``, "The outer step one period ahead");
2. inner loop every ``Ts`` (1 kHz): inverse dynamics of the controller's model along the plan
   plus the observer's correction,

       Q = M(u_p) v + c(u_p, u_p') + kb u_p + beta u_p' + grad V(u_p) - d_hat - D_inj e_hat',

   tension allocation F (>= pretension; smooth in Q for opposing tendon pairs), and the tendon
   travel x = B^T u_p + F / k_t that realises F on series-elastic tendons when the wrist is on
   the plan, led by the stepper's stopping distance. The tendons' own stiffness then holds the
   wrist to the plan at any frequency;
3. a delay-compensated extended-state observer
   (:class:`~softwrist.control.disturbance_observer.DelayedESO`) estimates from the camera the
   torque the model misses and the stiffness error, and (with the hand) damps the wrist; a
   frame that carries the tracker's covariance (``Frame.cov``) is weighted by it (a Kalman
   gain against that frame's noise), one without by the nominal gain.

Health (``docs/health.md``): the design keeps its own clock (re-anchored when the caller's time
is not finite, goes back or jumps), rejects implausible frames, keeps its estimates in their
bands and its outputs finite and in range; :attr:`RobustController.limits` are the thresholds,
:attr:`RobustController.health` counts what fired.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from softwrist.control.allocation import TendonAllocator
from softwrist.control.command import Command, Frame, PathLike
from softwrist.control.disturbance_observer import DelayedESO, ObserverSettings, ObserverTable
from softwrist.control.gravity_feedforward import GravityFeedforward
from softwrist.control.health import (
    FRAME_AGE_MAX_S,
    Clock,
    Fault,
    FrameGate,
    HealthRecord,
    check_pose,
    clamp_outputs,
    finite,
    health_limits,
)
from softwrist.control.inverse_dynamics import IDMPCSettings, double_integrator
from softwrist.control.live_preview import held_preview, is_live
from softwrist.control.mpc import LinearMPC, MPCStepResult
from softwrist.control.mpc_condensed import CondensedMPC
from softwrist.control.rate_damping import RateDamping, RateDampingSettings
from softwrist.control.tendon_command import PairAllocation, PairTable, TravelQuantiser
from softwrist.errors import ConfigError
from softwrist.model.actuation import tendon_travel
from softwrist.model.compiled import CompiledTable, CompiledWrist
from softwrist.model.dynamics import damping_coefficient, gravity_gradient, sliding_inertia
from softwrist.model.params import WristParams, check_range
from softwrist.model.table import frozen_array

__all__ = ["RobustController", "RobustSettings", "RobustTable", "inverse_dynamics_u"]

FloatArray = NDArray[np.float64]
#: a step later than this many periods after the last one is a stall of the loop
STALL_PERIODS = 2.5


@dataclass(frozen=True)
class RobustSettings:
    """Settings of :class:`RobustController`.

    Attributes
    ----------
    Ts : float
        Inner-loop period [s].
    mpc : IDMPCSettings
        Outer-loop MPC per axis (its ``Ts`` is the MPC period, a multiple of ``Ts``).
    observer : ObserverSettings
        Disturbance observer.
    pretension : float
        Tendon pretension [N] (keeps the antagonists taut).
    tendon_stiffness : float
        The controller's value of the series-elastic tendon stiffness k_t [N/m].
    stepper : bool
        True when the tendons are driven by travel (the observer's holding stiffness then
        includes the tendons).
    step_size : float
        Tendon travel of one motor microstep [m]; the travel command then moves only when it
        is more than ``hysteresis`` steps from the last one, so that noise does not make the
        motors dither across a step boundary (each step rings an undamped wrist). 0: off.
    hysteresis : float
        Dead band of the travel command [steps] (0.5: plain rounding).
    smooth_width : float
        Width w [N] of the smooth antagonistic-pair allocation (0: the QP allocator). For
        tendons in opposing pairs (n_j = -n_i) the pair's net tension D = F_i - F_j is fixed by
        Q, and the pair gets F_i = F_pre + (D + sqrt(D^2 + w^2)) / 2, F_j = F_i - D: the
        antagonist eases off smoothly instead of a kink at the pretension, so the tendon
        travel has no corners a stepper's acceleration limit cannot follow (on a circle
        each tendon changes role twice a turn).
    stepper_accel : float
        Acceleration limit of the motors [m/s^2] of tendon travel (0: no lead). A stepper
        driver moves towards its target on a trapezoidal profile that arrives at rest, so a
        motor chasing a moving target lags it by the stopping distance x'^2 / (2 A) (0.6 mm,
        1 N of tension, at the travel rate of the 35 deg move). The target is therefore put
        ahead of the wanted travel by that distance, x' |x'| / (2 A), x' from the plan.
    friction : float or None
        Capstan coefficient mu of the tendons in the holes to compensate [-] (0: off; None:
        the wrist's identified ``tendons.friction``, which ``softwrist identify
        --fit-friction`` writes, 0 when not identified). A tendon sliding towards its motor
        reaches the wrist with F e^(-mu w), w = |u_p| its wrap, and one paying out with
        F e^(mu w); the motor is therefore asked for F e^(mu w sigma), sigma_i =
        tanh(B_i^T u_p' / ``friction_speed`` - B_i^T e_bar / (b_max ``friction_error``)): the
        direction tendon i has to slide, from the plan's shortening rate B^T u_p' while the
        plan moves and from the camera's filtered error e_bar
        (:attr:`~softwrist.control.disturbance_observer.DelayedESO.frame_error`) once it
        rests (b_max = max |B|, the largest moment arm). A reversal the reference preview
        announces within ``friction_lead`` is switched ahead of the plan.
    friction_speed : float
        Tendon speed [m/s] over which the compensation changes sign (smooth, for the
        steppers and because a tendon at rest holds anything up to the friction).
    friction_error : float
        Filtered camera error [rad] that alone turns the compensation fully in the direction
        that reduces it (0: the plan's rate only). Without it the wrist the plan has brought to
        rest is held by the friction wherever it stopped, and the observer's integrator hunts
        across that band (the bare wrist on the twin at mu 0.2: +-5e-3 rad, a 2.5 s cycle).
    friction_lead : float
        How far ahead [s] the compensation anticipates each tendon's reversal (0: off; rounded
        to whole MPC periods, at most p - 1 of them). The reference's rate that far ahead,
        r_i = B_i^T u_ref'(t + lead) (the MPC's preview, linear between its samples), replaces
        the plan's B_i^T u_p' in sigma_i when the two have opposite signs: the tendon is
        about to reverse, and its capstan factor switches from e^(mu w) to e^(-mu w) (the
        motor's travel by F (e^(mu w) - e^(-mu w)) / k_t, the friction band) before the plan
        gets there. A tendon that only stops (the end of a move) is not anticipated. The lead
        is measured, not derived: on the twin at mu 0.2 the 0.5 Hz circle is best at 0.08-0.1
        s (docs/twin.md).
    gyro_damping : RateDampingSettings or None
        Active damping of the hand's S-bend mode from the hand gyro
        (:mod:`~softwrist.control.rate_damping`, docs/damping.md; samples by
        :meth:`RobustController.gyro`); None (the default): off.
    gravity_feedforward : bool
        Add gravity's generalised force from a measured gravity direction and held mass
        (:class:`~softwrist.control.gravity_feedforward.GravityFeedforward`, the controller's
        ``gravity``; docs/gravity-control.md) instead of the model's fixed ``gravity``. Off by
        default; the C export refuses it.
    gravity_lead : bool
        With ``gravity_feedforward``, the stepper lead's torque one period ahead uses the
        gravity predicted from the socket's rate then, so that the drive leads gravity's turn
        as it leads the plan's (docs/gravity-control.md); False: the present gravity.
    """

    Ts: float = 1e-3
    mpc: IDMPCSettings = field(
        default_factory=lambda: IDMPCSettings(
            Ts=0.01, p=20, m=5, weight_alpha=10.0, weight_alpha_dot=1.0, weight_dv=0.01
        )
    )
    observer: ObserverSettings = field(default_factory=ObserverSettings)
    pretension: float = 2.0
    tendon_stiffness: float = 2000.0
    stepper: bool = True
    step_size: float = 2 * math.pi * 0.008 / 3200
    hysteresis: float = 0.5
    smooth_width: float = 4.0
    stepper_accel: float = 0.0
    friction: float | None = None
    friction_speed: float = 1e-3
    friction_error: float = 3e-3
    friction_lead: float = 0.1
    gyro_damping: RateDampingSettings | None = None
    gravity_feedforward: bool = False
    gravity_lead: bool = True

    def __post_init__(self) -> None:
        check_range("robust.Ts", self.Ts, 0.0, 0.1, low_open=True, unit="s")
        check_range("robust.tendon_stiffness", self.tendon_stiffness, 0.0, low_open=True)
        check_range("robust.stepper_accel", self.stepper_accel, 0.0, unit="m/s^2")
        check_range("robust.smooth_width", self.smooth_width, 0.0, 1e3, unit="N")
        if self.friction is not None:
            check_range("robust.friction", self.friction, 0.0, 2.0)
        check_range("robust.friction_speed", self.friction_speed, 0.0, low_open=True, unit="m/s")
        check_range("robust.friction_error", self.friction_error, 0.0, 1.0, unit="rad")
        lead_max = (self.mpc.p - 1) * self.mpc.Ts
        check_range("robust.friction_lead", self.friction_lead, 0.0, lead_max, unit="s")
        ratio = self.mpc.Ts / self.Ts
        if abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(f"mpc.Ts = {self.mpc.Ts:g} s must be a multiple of Ts = {self.Ts:g} s")


def inverse_dynamics_u(
    cw: CompiledWrist, u: FloatArray, ud: FloatArray, udd: FloatArray
) -> FloatArray:
    """Q = M(u) u'' + c(u, u') + kb u + beta u' [N m], shape (2,) (no gravity).

    :meth:`~softwrist.model.compiled.CompiledWrist.inverse_dynamics` on arrays: the inverse
    of :meth:`~softwrist.model.compiled.CompiledWrist.acceleration`.
    """
    q = cw.inverse_dynamics(
        float(u[0]), float(u[1]), float(ud[0]), float(ud[1]), float(udd[0]), float(udd[1])
    )
    return np.array(q)


def _floats(
    u: FloatArray, ud: FloatArray, v: FloatArray
) -> tuple[float, float, float, float, float, float]:
    """(u, u', v) of a plan point (2,) each, as six floats."""
    return float(u[0]), float(u[1]), float(ud[0]), float(ud[1]), float(v[0]), float(v[1])


@dataclass(frozen=True, eq=False)
class RobustTable:
    """The numbers :class:`RobustController` computes with (its ``table``; module docstring).

    The sub-tables are the very objects the parts compute with: ``compiled`` is
    ``CompiledWrist.table`` of the inverse dynamics, ``pairs`` the smooth allocation's
    ``PairAllocation.table``, ``observer`` ``DelayedESO.table`` and ``mpc`` the condensed QP
    ``LinearMPC.table`` shared by both axes' MPCs (the same settings, equal tables).

    Attributes
    ----------
    compiled : CompiledTable
        Inertia series, sliding inertia, stiffness, damping and actuation map of the model.
    pairs : PairTable
        Opposing pairs of the smooth allocation (empty: the QP allocator).
    observer : ObserverTable
        The delay-compensated ESO.
    mpc : CondensedMPC
        The outer MPC of one axis (the double integrator, x = [u', u]).
    B : ndarray, shape (2, N_t), read-only
        Actuation map [m].
    length_map : ndarray, shape (N_t, 5) or (0, 5), read-only
        The identified taut travel ``(rho, kxx, kyy, kxy, c)`` per tendon [-, m, m, m, m]
        (empty: B^T u).
    every : int
        Inner steps per MPC step.
    fmax : float
        Tension limit [N].
    friction : float
        The capstan friction coefficient compensated [-] (0: off).
    friction_error_scale : float
        b_max ``friction_error`` [m]: the tendon travel of the filtered camera error that
        turns the compensation fully (0: the plan's rate alone).
    friction_lead_steps : int
        ``friction_lead`` in whole MPC periods (0: off).
    """

    compiled: CompiledTable
    pairs: PairTable
    observer: ObserverTable
    mpc: CondensedMPC
    B: FloatArray
    length_map: FloatArray
    every: int
    fmax: float
    friction: float
    friction_error_scale: float
    friction_lead_steps: int

    @cached_property
    def columns(self) -> tuple[tuple[float, float], ...]:
        """The columns ``(b_x, b_y)`` of :attr:`B` as floats [m]."""
        return tuple((float(bx), float(by)) for bx, by in self.B.T)

    @cached_property
    def length_rows(self) -> tuple[tuple[float, float, float, float, float], ...]:
        """:attr:`length_map` as tuples of floats."""
        return tuple(
            (float(a), float(b), float(c), float(d), float(e)) for a, b, c, d, e in self.length_map
        )


@dataclass(frozen=True, eq=False)
class _OuterStep:
    """An outer step solved ahead (:meth:`RobustController._solve`): the plan from its instant
    ``plan0[1]`` [s], the predicted moves [rad/s^2], the first knot, the preview's rates
    (p, 2) [rad/s] and the MPC's result of the last axis."""

    plan0: tuple[tuple[float, float, float, float, float, float], float]
    moves: list[tuple[float, float]]
    knot: tuple[float, float, float, float]
    ref_rate: FloatArray
    result: MPCStepResult


class RobustController:
    """The robust 2-D ID-MPC (module docstring).

    Parameters
    ----------
    model : WristParams
        The controller's model (it may differ from the real wrist).
    settings : RobustSettings
        Loop rates, MPC, observer and actuation settings.

    Attributes
    ----------
    table : RobustTable
        Every number the step computes with (frozen; the C export is written from it).
    """

    def __init__(self, model: WristParams, settings: RobustSettings | None = None) -> None:
        self.model = model
        self.settings = settings or RobustSettings()
        s = self.settings
        self.Ts = s.Ts
        self._cw = CompiledWrist(model)
        self.allocator = TendonAllocator(model, s.pretension)
        self.B = self.allocator.B
        fmax = float(model.tendons.tension_max)
        self._pairs = PairAllocation(self.allocator, s.smooth_width, s.pretension, fmax)
        self._quantiser = TravelQuantiser(s.step_size, s.hysteresis)
        m0 = self._cw.profile(0.0)[0] + float(sliding_inertia(model)[0, 0])
        k_hold = model.stiffness
        if s.stepper:
            k_hold += s.tendon_stiffness * float((self.B @ self.B.T)[0, 0])
        self.observer = DelayedESO(s.observer, m0, k_hold, damping_coefficient(model), s.Ts)
        ad, bd, c = double_integrator(s.mpc.Ts)
        self._mpcs = [LinearMPC(ad, bd, c, s.mpc.mpc_settings()) for _ in range(2)]
        self.table = RobustTable(
            compiled=self._cw.table,
            pairs=self._pairs.table,
            observer=self.observer.table,
            mpc=self._mpcs[0].table,
            B=self.B,
            length_map=frozen_array(np.reshape(model.tendons.length_map, (-1, 5))),
            every=round(s.mpc.Ts / s.Ts),
            fmax=fmax,
            friction=float(model.tendons.friction if s.friction is None else s.friction),
            # b_max friction_error [m]: the tendon travel error that turns the compensation fully
            friction_error_scale=float(np.abs(self.B).max()) * s.friction_error,
            friction_lead_steps=round(s.friction_lead / s.mpc.Ts),  # whole MPC periods
        )
        self._path: PathLike | None = None
        self._ref_rate = np.zeros((s.mpc.p, 2))
        #: what the health gates found (``docs/health.md``)
        self.health = HealthRecord()
        #: the health gates' thresholds (``docs/health.md``, Section 1)
        self.limits = health_limits(
            model, self.B, m0, Ts=s.Ts, outer_Ts=s.mpc.Ts, tendon_stiffness=s.tendon_stiffness,
            noise_std=s.observer.noise_std,
            frame_age_max=min(FRAME_AGE_MAX_S, self.observer.history_span),
            plan_span=s.mpc.p * s.mpc.Ts,  # the plan follows the MPC's predicted sequence
        )  # fmt: skip
        self._clock = Clock(self.limits, s.Ts, self.health)
        self.observer.gate = FrameGate(self.limits, self.health)
        self._held = self._rest_command(np.zeros(2))
        #: the gyro damping term (None: off)
        self.rate_damping = None
        if s.gyro_damping is not None:
            k_tendon = k_hold - model.stiffness  # the taut tendons' stiffness of the tip angle
            self.rate_damping = RateDamping(model, s.gyro_damping, s.Ts, k_tendon)
        #: the board's mean delay of the travel [s] (:meth:`set_board_delay`)
        self.board_delay = 0.0
        #: gravity's feed-forward from measurements (settings ``gravity_feedforward``; None: off)
        self.gravity: GravityFeedforward | None = None
        if s.gravity_feedforward:
            if model.gravity_on:
                raise ConfigError(
                    "gravity_feedforward measures gravity: the model's gravity_on must be false"
                )
            self.gravity = GravityFeedforward(model)

    def _rest_command(self, u0: FloatArray) -> Command:
        """The safe output before a valid one: pretension, at rest at ``u0`` (2,) [rad]."""
        s = self.settings
        f = np.full(self.B.shape[1], s.pretension)
        travel = tendon_travel(f, self.taut_travel(u0), s.tendon_stiffness)
        return Command(tensions=f, travel=travel, u_est=np.asarray(u0, float), v=np.zeros(2))

    def _safe(self) -> Command:
        """The last valid command's tensions and travel, v = 0 (``docs/health.md``, 5)."""
        h = self._held
        return Command(tensions=h.tensions, travel=h.travel, u_est=h.u_est, v=np.zeros(2))

    @property
    def mpcs(self) -> tuple[LinearMPC, LinearMPC]:
        """The outer MPCs of the two curvature axes (both compute with ``table.mpc``)."""
        return self._mpcs[0], self._mpcs[1]

    @property
    def friction(self) -> float:
        """The capstan coefficient compensated [-] (``table.friction``)."""
        return self.table.friction

    @property
    def friction_error_scale(self) -> float:
        """b_max ``friction_error`` [m] (``table.friction_error_scale``)."""
        return self.table.friction_error_scale

    @property
    def friction_lead_steps(self) -> int:
        """``friction_lead`` in whole MPC periods (``table.friction_lead_steps``)."""
        return self.table.friction_lead_steps

    def reset(self, path: PathLike) -> None:
        """Start at rest on the path's start, following ``path``.

        Raises
        ------
        ConfigError
            For a start pose that is not finite or beyond the bending range; the state is
            then untouched.
        """
        u0, ud0, _ = path(np.array([0.0]))
        try:
            check_pose("robust reset", u0[0], ud0[0])
        except ValueError as exc:
            self.health.flag(Fault.RESET_REFUSED, str(exc))
            raise
        self._path = path
        self._plan0 = (_floats(u0[0], ud0[0], np.zeros(2)), 0.0)
        self._moves: list[tuple[float, float]] = [(0.0, 0.0)]
        ux0, uy0, vx0, vy0, _, _ = self._plan0[0]
        self._knots: list[tuple[float, float, float, float]] = [(ux0, uy0, vx0, vy0)]
        self._next_outer = 0.0  # the first outer instant: the reset's step is for t = 0
        #: (t, u_p, u_p') one period after the last step: where this step's command is meant
        #: to have the wrist at the next step on time
        self._commanded: tuple[float, FloatArray, FloatArray] | None = None
        self._stale_until = -math.inf  # frames exposed before this do not correct [s]
        for i, mpc in enumerate(self._mpcs):
            mpc.reset(x0=np.array([ud0[0, i], u0[0, i]]), u_prev=np.zeros(1))
        self._ref_rate = np.zeros((self.settings.mpc.p, 2))
        self.observer.reset()
        self._quantiser.reset()
        if self.rate_damping is not None:
            self.rate_damping.reset()
        self._clock.reset()
        self.health.clear_last()
        self._held = self._rest_command(np.asarray(u0[0], dtype=float))
        self._pending: _OuterStep | None = self._solve(0.0)  # a reset is not a tick

    def follow(self, path: PathLike) -> None:
        """Follow ``path`` from the next MPC step solved on (the one after the next instant:
        that instant's step is already solved), keeping the plan and the observer."""
        self._path = path

    @property
    def wants_gyro(self) -> bool:
        """Whether the design damps from the hand gyro (settings ``gyro_damping``)."""
        return self.rate_damping is not None

    def gyro(self, gyro_hand: FloatArray, gyro_base: FloatArray | None = None) -> None:
        """One gyro sample for the next :meth:`update`: the hand's and the socket's rates (3,)
        [rad/s], each in its own frame (None: a fixed base); ignored when damping is off."""
        if self.rate_damping is not None:
            self.rate_damping.sample(self._held.u_est, gyro_hand, gyro_base)

    def plan(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The plan u_p, u_p', v at time ``t`` [s]: the MPC's predicted trajectory from its
        last step, quadratic within each MPC period, with the period's predicted move
        (``docs/timing.md``: a step that comes late finds the plan where the MPC meant it to
        be then; beyond the horizon the plan rests at the horizon's end)."""
        (ux, uy, vx, vy, ax, ay), t0 = self._plan0
        tau = t - t0
        period = self.settings.mpc.Ts
        j = math.ceil(tau / period - 1e-9) - 1
        if j >= len(self._moves):  # beyond the horizon: its end, at rest
            ux, uy, _, _ = self._knot(len(self._moves))
            return np.array((ux, uy)), np.zeros(2), np.zeros(2)
        if j > 0:  # a later period of the prediction (only when a step came late)
            ux, uy, vx, vy = self._knot(j)
            ax, ay = self._moves[j]
            tau -= j * period
        h = 0.5 * tau * tau
        return (
            np.array((ux + vx * tau + ax * h, uy + vy * tau + ay * h)),
            np.array((vx + ax * tau, vy + ay * tau)),
            np.array((ax, ay)),
        )

    def _solve(self, t: float) -> _OuterStep:
        """The outer step of the instant ``t`` [s], solved one MPC period ahead: from
        :meth:`plan` at ``t`` (the plan in force) and the preview ``path(t + Ts_mpc (1..p))``
        (``docs/export.md``, "The outer step one period ahead"), or of a live path its pose at
        ``t``, held: what the source says of that instant one period before it (a source of
        velocity commands carries its present pose that far by its present command), and
        nothing later. The MPCs advance (their warm start and last MV); the plan changes only
        when the step is taken at ``t``."""
        assert self._path is not None
        p = self.settings.mpc.p
        u, ud, _ = self.plan(t)
        if is_live(self._path):  # no future to preview: its pose at the instant, held
            ref_u, ref_ud = held_preview(self._path, t, p)
        else:
            ref_u, ref_ud, _ = self._path(t + self.settings.mpc.Ts * np.arange(1, p + 1))
        v = np.zeros(2)
        res: MPCStepResult | None = None
        moves = []
        for i, mpc in enumerate(self._mpcs):
            ref = np.column_stack([ref_ud[:, i], ref_u[:, i]])
            res = mpc.step(None, ref, x=np.array([ud[i], u[i]]))
            v[i] = float(res.u[0])
            moves.append(res.u_pred[:, 0] if res.ok else np.full(p, v[i]))
        assert res is not None
        return _OuterStep(
            plan0=(_floats(u, ud, v), t),
            moves=[(float(a), float(b)) for a, b in zip(*moves, strict=True)],
            knot=(float(u[0]), float(u[1]), float(ud[0]), float(ud[1])),
            ref_rate=np.asarray(ref_ud, dtype=float),
            result=res,
        )

    def _take(self) -> MPCStepResult | None:
        """Put the step solved ahead for this instant in force (None: there is none, after a
        plan restart that a C library in background mode may not have re-solved in time;
        Python solves every request at once, so it always has one)."""
        step, self._pending = self._pending, None
        if step is None:
            return None
        self._plan0, self._moves, self._knots = step.plan0, step.moves, [step.knot]
        self._ref_rate = step.ref_rate
        return step.result

    def _knot(self, j: int) -> tuple[float, float, float, float]:
        """The predicted (ux, uy, ux', uy') at the start of the ``j``-th MPC period of the last
        step (the double integrator with the predicted moves, exact)."""
        knots, period = self._knots, self.settings.mpc.Ts
        while len(knots) <= j:
            ux, uy, vx, vy = knots[-1]
            ax, ay = self._moves[len(knots) - 1]
            h = 0.5 * period * period
            knots.append((ux + vx * period + ax * h, uy + vy * period + ay * h,
                          vx + ax * period, vy + ay * period))  # fmt: skip
        return knots[j]

    def model_force(
        self, u: FloatArray, ud: FloatArray, v: FloatArray, ahead: float = 0.0
    ) -> FloatArray:
        """The model's torque along the plan, inverse dynamics plus gravity (the model's, or
        the measured one of :attr:`gravity`, predicted ``ahead`` [s]), (2,) [N m]."""
        ux, uy = u.tolist()
        vx, vy = ud.tolist()
        ax, ay = v.tolist()
        q = np.array(self._cw.inverse_dynamics(ux, uy, vx, vy, ax, ay))
        if self.model.gravity_on:
            q = q + gravity_gradient(self.model, u)
        elif self.gravity is not None:
            q = q + self.gravity.torque(u, ud, ahead)
        return q

    def generalized_force(self, u: FloatArray, ud: FloatArray, v: FloatArray) -> FloatArray:
        """Model torque along the plan plus the observer's correction, Q (2,) [N m]."""
        return self._correct(self.model_force(u, ud, v), u)

    def _correct(self, q_model: FloatArray, u: FloatArray) -> FloatArray:
        return q_model - self.observer.torque(u) + self.observer.injected()

    def allocate(self, q: FloatArray) -> FloatArray:
        """Tendon tensions (N_t,) [N] for Q (2,) [N m] (settings ``smooth_width``:
        :class:`~softwrist.control.tendon_command.PairAllocation`)."""
        return self._pairs(q)

    def _with_friction(self, f: FloatArray, u: FloatArray, ud: FloatArray, t: float) -> FloatArray:
        """Motor tensions that deliver ``f`` at the wrist through the capstan friction of the
        holes (settings ``friction``, ``friction_speed``, ``friction_error``,
        ``friction_lead``) at time ``t`` [s], clipped to [0, tension_max]."""
        tab = self.table
        speed, fmax = self.settings.friction_speed, tab.fmax
        vx, vy = float(ud[0]), float(ud[1])
        n = tab.friction_lead_steps
        wx = wy = 0.0  # the reference's rate friction_lead ahead
        if n > 0:
            frac = (t - self._plan0[1]) / self.settings.mpc.Ts
            r0, r1 = self._ref_rate[n - 1], self._ref_rate[n]
            wx = float(r0[0] + frac * (r1[0] - r0[0]))
            wy = float(r0[1] + frac * (r1[1] - r0[1]))
        ex, ey = (float(v) for v in self.observer.frame_error)
        scale = tab.friction_error_scale
        mu_wrap = tab.friction * math.hypot(float(u[0]), float(u[1]))
        out = []
        for (bx, by), fi in zip(tab.columns, f.tolist(), strict=True):
            rate = bx * vx + by * vy
            ahead = bx * wx + by * wy
            if rate * ahead < 0:  # a reversal within the lead
                rate = ahead
            arg = rate / speed
            if scale > 0:
                arg = arg - (bx * ex + by * ey) / scale
            out.append(min(max(fi * math.exp(mu_wrap * math.tanh(arg)), 0.0), fmax))
        return np.array(out)

    def _stopping_lead(
        self, t: float, travel: FloatArray, q: FloatArray, u0: FloatArray, q0: FloatArray
    ) -> FloatArray:
        """x' |x'| / (2 A) + x' t_b with x' the plan's travel rate (settings
        ``stepper_accel``; A = 0: no first term) and t_b :attr:`board_delay`.

        x' is the difference of the travel one period ahead on the plan, with the same
        disturbance offset (its jumps at the frames are not a motion to lead) and the
        stiffness correction -theta u_p, which moves with the plan. ``u0`` and ``q0`` are the
        plan and the model's torque at ``t``.
        """
        h = self.Ts
        u1, ud1, v1 = self.plan(t + h)
        dq = self.model_force(u1, ud1, v1, h if self.settings.gravity_lead else 0.0) - q0
        dq = dq - (self.observer.torque(u1) - self.observer.torque(u0))
        f1 = self.allocate(q + dq)
        k_t = self.settings.tendon_stiffness
        rate = (tendon_travel(f1, self.taut_travel(u1), k_t) - travel) / h
        accel = self.settings.stepper_accel
        stopping = rate * np.abs(rate) / (2 * accel) if accel > 0 else 0.0 * rate
        return np.asarray(stopping + rate * self.board_delay, dtype=float)

    def set_board_delay(self, delay_s: float) -> None:
        """The mean delay t_b [s] the board adds to the travel from now on (its input
        shaper's sum A_i t_i, ``docs/timing.md``): the travel is led by x' t_b, so that the
        shaped motion is the plan's at its time (to O(x'' t_b^2)). 0 (the default): none."""
        if not (math.isfinite(delay_s) and 0.0 <= delay_s <= self.settings.mpc.Ts * 10):
            raise ConfigError(f"board delay must be in [0, {self.settings.mpc.Ts * 10:g}] s, "
                              f"got {delay_s!r}")  # fmt: skip
        self.board_delay = float(delay_s)

    def taut_travel(self, u: FloatArray) -> FloatArray:
        """The travel s(u) (N_t,) [m] at which each tendon is just taut at the bend u (2,):
        B^T u, or the wrist's identified length map (``tendons.length_map``) rho_i B_i^T u
        + kxx_i ux^2 + kyy_i uy^2 + kxy_i ux uy + c_i."""
        tab = self.table
        if not tab.length_rows:
            return np.asarray(tab.B.T @ u, dtype=float)
        ux, uy = float(u[0]), float(u[1])
        xx, yy, xy = ux * ux, uy * uy, ux * uy
        return np.array([
            rho * (bx * ux + by * uy) + kxx * xx + kyy * yy + kxy * xy + c
            for (bx, by), (rho, kxx, kyy, kxy, c) in zip(
                tab.columns, tab.length_rows, strict=True
            )
        ])  # fmt: skip

    def update(self, t: float, frame: Frame | None) -> Command:
        """One inner step at time ``t`` [s] with the newest camera frame (or None); the health
        gates first (``docs/health.md``: a refused call returns the safe output)."""
        self.health.begin(t)
        if self._path is None:
            self.health.flag(Fault.NOT_RESET, "update before reset: no reference to follow")
            return self._safe()
        tau = self._clock.admit(t)
        if tau is None:
            return self._safe()
        t = tau  # the design's clock from here on
        gate = self.observer.gate
        assert gate is not None
        if frame is not None and not gate.check(frame, t, self._clock.map(frame.t_exposure)):
            frame = None
        res = None
        instant = t >= self._next_outer - 0.5 * self.Ts  # the MPC period, on the measured time
        if instant:
            res = self._take()  # solved one period ago: no outer MPC is solved in a tick
            self._next_outer = t + self.table.every * self.Ts  # the table's MPC period
        u, ud, v = self.plan(t)
        restarted = False
        if not (finite(u, ud, v) and math.hypot(float(u[0]), float(u[1])) <= self.limits.bend_max):
            self._restart_plan(t)
            u, ud, v = self.plan(t)
            restarted = True
        if instant or restarted:  # the next instant's step, from the plan now in force
            self._pending = self._solve(self._next_outer)
        if self._commanded is not None and t - self._commanded[0] > STALL_PERIODS * self.Ts:
            # a stall: the motors catch up with the plan for about as long again, and a frame
            # meanwhile measures that lag, not a torque the model misses (docs/timing.md)
            self._stale_until = t + 2.0 * (t - self._commanded[0] + self.Ts + self.board_delay)
        t_e = math.nan if frame is None else self._clock.map(frame.t_exposure)
        if frame is not None and t_e < self._stale_until:
            frame = None
        if frame is not None:
            # the prior of a frame is the plan the command in force was computed for: the one
            # at the last step plus one period when the cycle came late (docs/timing.md)
            u_c, ud_c = u, ud
            if self._commanded is not None and t_e > self._commanded[0] + 0.5 * self.Ts:
                _, u_c, ud_c = self._commanded
            self.observer.correct(t, t_e, frame.u, u_c, ud_c, frame.cov)
        q_model = self.model_force(u, ud, v)
        q = self._correct(q_model, u)
        if self.rate_damping is not None:
            q = q + self.rate_damping.torque()
        f = self.allocate(q)
        shortening = self.taut_travel(u)
        travel = tendon_travel(f, shortening, self.settings.tendon_stiffness)
        lead: FloatArray | float = 0.0
        if self.settings.stepper_accel > 0 or self.board_delay > 0:
            lead = self._stopping_lead(t, travel, q, u, q_model)
        if self.table.friction > 0:
            f = self._with_friction(f, u, ud, t)
            travel = tendon_travel(f, shortening, self.settings.tendon_stiffness)
        travel = travel + lead
        if not finite(f, travel):
            self.health.flag(Fault.OUTPUT_NONFINITE, "non-finite output: observer reset, held")
            self.observer.reset()
            return self._safe()
        travel = self._quantiser(travel)
        f, travel = clamp_outputs(f, travel, self.limits, self.health)
        u_est = u + self.observer.deviation
        self.observer.predict(t, u)
        u1, ud1, _ = self.plan(t + self.Ts)
        self._commanded = (t + self.Ts, u1, ud1)
        self._held = Command(tensions=f, travel=travel, u_est=u_est, v=v, mpc=res)
        return self._held

    def _restart_plan(self, t: float) -> None:
        """A plan that is no longer finite or in range restarts at rest on the reference at
        ``t`` [s], with a fresh observer (``docs/health.md``, Section 5, step 2)."""
        assert self._path is not None
        self.health.flag(Fault.PLAN_RESET, f"plan not finite or beyond range at t = {t:.6g} s")
        u0, _, _ = self._path(np.array([t]))
        u = np.asarray(u0[0], dtype=float)
        if not (finite(u) and math.hypot(float(u[0]), float(u[1])) <= self.limits.bend_max):
            u = np.zeros(2)
        self._plan0 = (_floats(u, np.zeros(2), np.zeros(2)), t)
        for i, mpc in enumerate(self._mpcs):
            mpc.reset(x0=np.array([0.0, u[i]]), u_prev=np.zeros(1))
        self.observer.reset()
