"""Identification of stiffness, damping and moment arm from a logged trajectory.

In a bending plane gamma (fixed or slowly varying), the planar equation of motion is linear in
the unknowns:

    M(a) a'' + C(a) a'^2 = rho S(t) - kb a - beta a' - m_h Y_h(t),
    S = r sum_i F_i cos(gamma - phi_i)          (tendon moment of the configured layout),

with rho the moment-arm scale (effective / configured tendon radius), kb [N m/rad], beta
[N m s/rad] and, optionally, the payload mass m_h entering through its share Y_h of the inertia
terms. The inertia M, C of the wrist itself come from the configuration. a' and a'' are taken
from a Savitzky-Golay fit (cubic, window ``window_s``) of the logged angle, so a noisy log is
smoothed before it is differentiated. The motion is projected on its dominant plane g0 (the
alpha^2-weighted mean azimuth), which
gives a signed angle that may cross zero. The least-squares fit reports the residual RMS and the
parameters' standard deviations sigma^2 (X^T X)^-1.

Tendon friction (``fit_friction``): a tendon of tension F_i wrapped through the holes by the
bend loses mu w F_i of its tension to capstan friction (first order in mu w), the wrap w being
the bend |a| for a constant-curvature path; so the friction moment opposes the motion,

    Q_f = -mu sign(a') |a| r sum_i F_i |cos(g0 - phi_i)|,

and mu enters linearly (sign(a') is taken as tanh(a' / 0.05 rad/s), so that the samples near
rest, where dry friction is anything up to its limit, weigh little).

Scale note: with a light wrist (no hand) M a'' is tiny and the equation is almost homogeneous,
so only the ratios kb / rho and beta / rho are identifiable; then rho is fixed at 1 unless
``fit_moment_arm`` is asked for explicitly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.signal import savgol_filter

from softwrist.errors import ConfigError
from softwrist.io.logs import FLAG_STOPPING, LogTable, read_table
from softwrist.model.actuation import step_towards
from softwrist.model.dynamics import damping_coefficient
from softwrist.model.params import WristParams
from softwrist.model.planar import planar_terms

__all__ = [
    "IdentificationResult",
    "LengthLog",
    "LengthMap",
    "TrajectoryLog",
    "fit_length_map",
    "fitted_wrist",
    "identify",
    "motors_at_rest",
    "read_length_log",
    "read_log",
]

FloatArray = NDArray[np.float64]
REQUIRED = ("t", "alpha", "gamma")
#: Speed [rad/s] below which the friction's sign is smoothed (tanh(a' / FRICTION_SPEED)).
FRICTION_SPEED = 0.05
#: Largest condition number of a tendon's (column-scaled) length-map regressors: three runs
#: held at 0, 20 and 35 deg in one plane and 30 deg in the other give 12, the same without
#: the 35 deg run 900-1000, where the moment arm and the chords trade off and the log's
#: scatter about two bends decides the fit (rho 0.85 instead of 1).
LENGTH_CONDITION_MAX = 100.0
#: The terms of the length map, in the order of a ``tendons.length_map`` row.
LENGTH_TERMS = ("rho", "kxx", "kyy", "kxy", "c")


@dataclass(frozen=True, eq=False)
class TrajectoryLog:
    """The columns of a log the identification needs (shapes (N,), (N, N_t)).

    Attributes
    ----------
    t, alpha, gamma : ndarray
        Time [s], bending angle [rad], bending-plane azimuth [rad].
    tensions : ndarray, shape (N, N_t)
        Tendon tensions [N] in the order of the wrist's ``tendons.labels``.
    """

    t: FloatArray
    alpha: FloatArray
    gamma: FloatArray
    tensions: FloatArray


@dataclass(frozen=True)
class IdentificationResult:
    """Fitted parameters with their standard deviations and the fit's residual.

    Attributes
    ----------
    stiffness, damping : float
        kb [N m / rad] and beta [N m s / rad].
    moment_arm_scale : float
        rho: effective / configured tendon radius.
    payload_mass : float or None
        m_h [kg] when fitted.
    friction : float or None
        Capstan coefficient mu [-] of the tendons in the holes, when fitted.
    std : dict of str to float
        Standard deviation of each fitted value (same keys as the attribute names).
    residual_rms : float
        RMS of the equation residual [N m].
    samples : int
        Number of samples used.
    """

    stiffness: float
    damping: float
    moment_arm_scale: float
    payload_mass: float | None
    std: dict[str, float]
    residual_rms: float
    samples: int
    friction: float | None = None


def read_log(path: str | Path, wrist: WristParams) -> TrajectoryLog:
    """Read ``t, alpha, gamma`` and the tensions of the wrist's tendons from a log.

    A ``trajectory.csv`` of ``softwrist simulate``, a log of ``softwrist run`` (the one format,
    :func:`softwrist.io.logs.read_log`: the estimate where the true angle is unknown, the safe
    stop left out) or any CSV with the columns ``t, alpha, gamma, F<label>``. Rows cut short
    (a truncated or damaged file), any other bad row, a file that is not UTF-8 text, or fewer
    than 20 finite samples raise ConfigError.
    """
    table = _complete_table(path)
    r = table.result()
    labels = list(r.tendon_labels)
    missing = [f"F{k}" for k in wrist.tendons.labels if k not in labels]
    if missing:
        raise ConfigError(f"{table.path}: missing column(s) {', '.join(missing)}")
    tensions = r.tensions[:, [labels.index(k) for k in wrist.tendons.labels]]
    data = np.column_stack([r.t, r.alpha, r.gamma, tensions])
    if data.shape[0] < 20 or not np.all(np.isfinite(data)):
        raise ConfigError(
            f"{table.path}: need >= 20 rows of finite numbers, got {data.shape[0]} rows"
        )
    return TrajectoryLog(data[:, 0], data[:, 1], data[:, 2], data[:, 3:])


def _complete_table(path: str | Path) -> LogTable:
    """The log ``path`` (:func:`~softwrist.io.logs.read_table`); ConfigError if a row is cut
    short: a fit of a truncated file would pass for a fit of the whole run."""
    table = read_table(path)
    if table.dropped:
        raise ConfigError(
            f"{table.path}: {table.dropped} row(s) have fewer values than the header (a "
            "truncated or damaged log); identify fits complete logs only: remove the cut row(s) "
            "to fit the rest"
        )
    return table


@dataclass(frozen=True, eq=False)
class LengthLog:
    """What the length map is fitted from (:func:`read_length_log`), shapes (N, 2), (N, N_t).

    Attributes
    ----------
    u : ndarray
        Bends (ux, uy) [rad] (the estimate where the true bend is unknown).
    travel, tensions : ndarray
        Motor travel [m] and tendon tension [N] of each tendon, in the wrist's tendon order.
    tendon_stiffness : float
        k_t [N/m] of the run.
    """

    u: FloatArray
    travel: FloatArray
    tensions: FloatArray
    tendon_stiffness: float


def _loop_setting(meta: dict[str, object], path: Path, *keys: str) -> float:
    node: object = meta.get("settings", {})
    for k in ("loop", *keys):
        node = node.get(k) if isinstance(node, dict) else None
    if not isinstance(node, int | float) or isinstance(node, bool) or not node > 0:
        raise ConfigError(f"{path}: the sidecar has no settings.loop.{'.'.join(keys)} (a log of "
                          "`softwrist run` is needed for the length map)")  # fmt: skip
    return float(node)


def read_length_log(path: str | Path, wrist: WristParams) -> LengthLog:
    """Bends, motor travels and tensions of a ``softwrist run`` log (rig or virtual rig).

    The travel is ``motor_F<label>_pos`` [microsteps] over the steps per metre of the run's
    stepper (sidecar ``settings.loop.stepper``), the tension ``Ftrue<label>`` where the plant
    reports it (virtual rig) and the commanded ``F<label>`` otherwise, k_t the run's
    ``settings.loop.spring.k_t_n_per_m``. Only the rows where every motor stands at rest are
    kept (:func:`motors_at_rest`): there s = x - F / k_t is exact, while a moving motor's
    reported position and the tension are not of the same instant (on the virtual rig the
    device's reported position runs on the wall clock, the plant's motors on the simulated one:
    0.8 mm apart in a 35 deg move). The safe stop's rows are left out.

    Raises
    ------
    ConfigError
        A missing column or sidecar setting (a simulation's ``trajectory.csv`` has no motor
        positions), a row cut short.
    """
    table = _complete_table(path)
    r = table.result()
    pos = [f"motor_F{k}_pos" for k in wrist.tendons.labels]
    tgt = [f"motor_F{k}_target" for k in wrist.tendons.labels]
    missing = [c for c in (*pos, *tgt) if c not in table.columns]
    if missing:
        raise ConfigError(f"{table.path}: missing column(s) {', '.join(missing)} (the length "
                          "map needs the motor targets and positions of a `softwrist run` "
                          "log)")  # fmt: skip

    def setting(*keys: str) -> float:
        return _loop_setting(table.meta, table.path, *keys)

    per_metre = (setting("stepper", "steps_per_rev") * setting("stepper", "microsteps")
                 / (2 * math.pi * setting("stepper", "pulley_radius_m")))  # fmt: skip
    k_t = setting("spring", "k_t_n_per_m")
    flags = table.columns["flags"].astype(np.int64) if "flags" in table.columns else None
    keep = np.ones(r.t.size, bool) if flags is None else (flags & FLAG_STOPPING) == 0
    steps = np.column_stack([table.columns[c][keep] for c in pos])
    targets = np.column_stack([table.columns[c][keep] for c in tgt])
    rest = motors_at_rest(r.t, targets, steps, setting("stepper", "max_speed_steps_s"),
                          setting("stepper", "max_accel_steps_s2"))  # fmt: skip
    travel = steps / per_metre
    labels = list(r.tendon_labels)
    tensions = r.tensions[:, [labels.index(k) for k in wrist.tendons.labels]]
    u = np.column_stack([r.ux, r.uy])
    ok = np.all(np.isfinite(u), axis=1) & np.all(np.isfinite(travel), axis=1)
    ok &= np.all(np.isfinite(tensions), axis=1) & rest
    return LengthLog(u[ok], travel[ok], tensions[ok], k_t)


def motors_at_rest(
    t: FloatArray, targets: FloatArray, reported: FloatArray, max_speed: float, max_accel: float
) -> NDArray[np.bool_]:
    """Rows (N,) of a run log where every motor stands at rest on its target.

    The motors are replayed from the log's own commands: each row's targets [microsteps]
    (N, N_t) act from its time t [s] (N,) on, every motor starts at rest at the first row's
    reported position and follows the stepper's time-optimal profile
    (:func:`~softwrist.model.actuation.step_towards`, speed and acceleration limits
    [microsteps/s, /s^2]), as the rig's firmware and the virtual rig's plant move it. A row is
    at rest when, at its time, every replayed motor has arrived (at rest on the targets of the
    row before), the row's own targets are the same, and the device reports the same position
    (``reported``, (N, N_t): on the rig, the motor's own word). The replay depends only on the
    commands, and the report can only take rows away: every row kept is exact, whatever the
    timing of the serial link (on the virtual rig the report runs on the wall clock).
    """
    t, tgt, rep = (np.asarray(a, dtype=float) for a in (t, targets, reported))
    n = t.size
    rest = np.zeros(n, dtype=bool)
    if n < 2 or not np.all(np.isfinite(rep[0])):
        return rest
    p, v = rep[0].copy(), np.zeros(rep.shape[1])
    for k in range(1, n):
        prev = tgt[k - 1]
        if not np.all(np.isfinite(prev)):
            continue  # no command (a note row): the motors keep their state
        if np.any(v) or not np.array_equal(p, prev):
            p, v = step_towards(p, v, prev, float(t[k] - t[k - 1]), max_speed, max_accel)
        rest[k] = (
            not np.any(v)
            and np.array_equal(p, prev)
            and np.array_equal(tgt[k], prev)
            and np.array_equal(rep[k], prev)
        )
    return rest


def _derivatives(t: FloatArray, a: FloatArray, window_s: float) -> tuple[FloatArray, ...]:
    dt = float(np.median(np.diff(t)))
    if not dt > 0 or np.any(np.abs(np.diff(t) - dt) > 0.01 * dt):
        raise ConfigError("the log's time column must be uniformly spaced and increasing")
    span = float(t[-1] - t[0])
    if not (round(window_s / dt) >= 5 and window_s <= span / 4):
        raise ConfigError(
            f"--window {window_s:g} s is out of range for this log; allowed [{5 * dt:g}, "
            f"{span / 4:g}] s (5 samples to a quarter of the log's {span:g} s)"
        )
    n = max(round(window_s / dt) | 1, 5)
    smooth = savgol_filter(a, n, 3)
    return (
        smooth,
        savgol_filter(a, n, 3, deriv=1, delta=dt),
        savgol_filter(a, n, 3, deriv=2, delta=dt),
    )


def identify(
    log: TrajectoryLog,
    wrist: WristParams,
    *,
    fit_moment_arm: bool = False,
    fit_payload: bool = False,
    fit_friction: bool = False,
    window_s: float = 0.05,
) -> IdentificationResult:
    """Least-squares fit of kb, beta (and rho, m_h) from a log (module docstring).

    Parameters
    ----------
    log : TrajectoryLog
        Logged trajectory (uniform time grid).
    wrist : WristParams
        Configuration: tendon layout and the wrist's own inertia.
    fit_moment_arm, fit_payload : bool
        Also fit rho and the payload mass m_h (``wrist.payload`` gives its geometry).
    fit_friction : bool
        Also fit the tendons' capstan friction coefficient mu (module docstring).
    window_s : float
        Savitzky-Golay window [s].
    """
    w = log.alpha**2
    g0 = math.atan2(float(w @ np.sin(log.gamma)), float(w @ np.cos(log.gamma)))
    signed = log.alpha * np.cos(log.gamma - g0)  # signed angle in the dominant plane g0
    gamma = np.full(signed.size, g0)
    del gamma
    a, ad, add = _derivatives(log.t, signed, window_s)
    edge = max(round(window_s / float(np.median(np.diff(log.t)))), 2)
    sl = slice(edge, a.size - edge)
    phi = np.asarray(wrist.tendons.angles)
    s = wrist.tendons.radius * np.sum(log.tensions * np.cos(g0 - phi), axis=1)
    bare = replace(wrist, payload=None) if fit_payload else wrist
    if fit_payload and wrist.payload is None:
        raise ConfigError("--fit-payload needs a [payload] table in the wrist config")
    unit = None
    if fit_payload and wrist.payload is not None:
        unit = replace(wrist, payload=replace(wrist.payload, mass=1.0))
    lhs, yh = np.empty(a.size), np.zeros(a.size)
    for k in range(a.size):
        pt = planar_terms(bare, float(a[k]), g0)
        lhs[k] = pt.M * add[k] + pt.C * ad[k] ** 2
        if unit is not None:
            pu = planar_terms(unit, float(a[k]), g0)
            yh[k] = (pu.M - pt.M) * add[k] + (pu.C - pt.C) * ad[k] ** 2
    cols, names = [-a, -ad], ["stiffness", "damping"]
    y = lhs.copy()
    if fit_moment_arm:
        cols.append(s)
        names.append("moment_arm_scale")
    else:
        y = y - s
    if fit_payload:
        cols.append(-yh)
        names.append("payload_mass")
    if fit_friction:
        grip = wrist.tendons.radius * np.sum(log.tensions * np.abs(np.cos(g0 - phi)), axis=1)
        cols.append(-np.tanh(ad / FRICTION_SPEED) * np.abs(a) * grip)
        names.append("friction")
    x = np.column_stack(cols)[sl]
    span = float(np.ptp(a[sl]))
    if span < 1e-4:
        raise ConfigError(
            f"the wrist does not move in the log (alpha spans {span:.1e} rad); nothing to fit"
        )
    scale = np.linalg.norm(x, axis=0)
    if np.any(scale == 0) or np.linalg.cond(x / scale) > 1e10:
        raise ConfigError(
            f"the log does not tell {', '.join(names)} apart (the motion is too simple for the "
            "fit; log a move that changes speed)"
        )
    coef, *_ = np.linalg.lstsq(x, y[sl], rcond=None)
    res = y[sl] - x @ coef
    dof = max(x.shape[0] - x.shape[1], 1)
    sigma2 = float(res @ res) / dof
    cov = sigma2 * np.linalg.inv(x.T @ x)
    val = dict(zip(names, (float(c) for c in coef), strict=True))
    if not fit_moment_arm:  # rho fixed at 1: the equation was divided by nothing
        val["moment_arm_scale"] = 1.0
    std = {n: math.sqrt(max(float(cov[i, i]), 0.0)) for i, n in enumerate(names)}
    return IdentificationResult(
        stiffness=val["stiffness"], damping=val["damping"],
        moment_arm_scale=val["moment_arm_scale"], payload_mass=val.get("payload_mass"),
        std=std, residual_rms=math.sqrt(float(res @ res) / res.size), samples=int(res.size),
        friction=val.get("friction"),
    )  # fmt: skip


def fitted_wrist(
    wrist: WristParams, fit: IdentificationResult, length_map: LengthMap | None = None
) -> WristParams:
    """``wrist`` with the fitted kb, damping ratio, tendon radius and payload mass, the
    tendons' friction (``tendons.friction``, which the robust design compensates; a negative
    fit is 0) when fitted and the tendon length map (``tendons.length_map``, which its travel
    reads) when given."""
    p = replace(wrist, stiffness=fit.stiffness)
    if fit.friction is not None:
        p = replace(p, tendons=replace(p.tendons, friction=max(fit.friction, 0.0)))
    if length_map is not None:
        p = replace(p, tendons=replace(p.tendons, length_map=length_map.rows()))
    if fit.payload_mass is not None and wrist.payload is not None:
        p = replace(p, payload=replace(wrist.payload, mass=fit.payload_mass))
    p = replace(p, tendons=replace(p.tendons, radius=wrist.tendons.radius * fit.moment_arm_scale))
    beta1 = damping_coefficient(replace(p, damping_ratio=1.0))
    return replace(p, damping_ratio=max(fit.damping / beta1, 0.0))


@dataclass(frozen=True)
class LengthMap:
    """Per-tendon length map: the travel at which tendon i is just taut at the bend u = (ux,
    uy) [rad],

        s_i(u) = rho_i r (ux cos phi_i + uy sin phi_i) + kxx_i ux^2 + kyy_i uy^2 + kxy_i ux uy
                 + c_i,

    the constant-curvature B^T u scaled by rho_i, plus the shortening a tendon gets from the
    bend alone, a quadratic form (a chain of discs shortens every tendon by its chords: in a
    hinge plane by l alpha^2 / (8 N^2) for N equal gaps, whatever the tendon's azimuth; out of
    the hinge planes a Cardan pair adds a cross term that depends on the azimuth), plus the
    slack c_i taken up before the tendon pulls.

    Attributes
    ----------
    rho : ndarray, shape (N_t,)
        Moment-arm scale of each tendon [-].
    kappa : ndarray, shape (N_t, 3)
        Bend shortening of each tendon (kxx, kyy, kxy) [m / rad^2] (0 where the log does not
        excite the term: ``fitted``).
    offset : ndarray, shape (N_t,)
        Slack c_i [m]: the travel at which the tendon is taut when straight.
    residual_rms : ndarray, shape (N_t,)
        RMS of each tendon's fit residual [m].
    samples : ndarray, shape (N_t,)
        Taut samples used per tendon.
    fitted : tuple of str
        The terms the log excites and the fit estimated (of ``rho, kxx, kyy, kxy, c``).
    """

    rho: FloatArray
    kappa: FloatArray
    offset: FloatArray
    residual_rms: FloatArray
    samples: FloatArray
    fitted: tuple[str, ...] = LENGTH_TERMS

    def shortening(self, u: FloatArray, wrist: WristParams) -> FloatArray:
        """s_i(u) - c_i [m] (the tendon's shortening), shape (..., N_t), for u (..., 2) [rad]."""
        u = np.asarray(u, dtype=float)
        cols = _length_columns(u, wrist)[..., :4]
        return np.asarray(np.einsum("...ik,ik->...i", cols, self._coef()[:, :4]))

    def _coef(self) -> FloatArray:
        return np.column_stack([self.rho, self.kappa, self.offset])

    def rows(self) -> tuple[tuple[float, ...], ...]:
        """The map as the wrist's ``tendons.length_map`` rows (rho, kxx, kyy, kxy, c)."""
        return tuple(tuple(float(v) for v in row) for row in self._coef())


def _length_columns(u: FloatArray, wrist: WristParams) -> FloatArray:
    """Regressors (..., N_t, 5): r (ux cos phi + uy sin phi), ux^2, uy^2, ux uy, 1."""
    phi = np.asarray(wrist.tendons.angles)
    ux, uy = u[..., :1], u[..., 1:2]
    cc = wrist.tendons.radius * (ux * np.cos(phi) + uy * np.sin(phi))
    ones = np.ones_like(cc)
    return np.stack([cc, ones * ux**2, ones * uy**2, ones * ux * uy, ones], axis=-1)


def fit_length_map(
    u: FloatArray,
    travel: FloatArray,
    tensions: FloatArray,
    tendon_stiffness: float,
    wrist: WristParams,
    min_tension: float = 0.25,
) -> LengthMap:
    """Fit the :class:`LengthMap` from logged bends, motor travels and tendon tensions.

    On a taut series-elastic tendon F_i = k_t (x_i - s_i), so each sample with F_i >=
    ``min_tension`` gives s_i = x_i - F_i / k_t; rho_i, kappa_i and c_i are its least-squares
    fit. A quadratic term the log does not excite (uy^2 and ux uy of a move in one plane: its
    column is below 1 % of the largest) is left out and kept at 0; terms that the bends do
    not tell apart (the condition number of the scaled regressors above
    :data:`LENGTH_CONDITION_MAX`: bends of one size in a plane) are refused.

    Parameters
    ----------
    u : ndarray, shape (N, 2)
        Bends (ux, uy) [rad].
    travel : ndarray, shape (N, N_t)
        Motor travel of each tendon [m] (motor position over steps per metre).
    tensions : ndarray, shape (N, N_t)
        Tendon tensions [N].
    tendon_stiffness : float
        k_t [N/m].
    wrist : WristParams
        The tendon layout (radius, azimuths).
    min_tension : float
        Samples of a tendon below this tension [N] (slack, or nearly) are left out.

    Raises
    ------
    ConfigError
        If a tendon has too few taut samples, or they do not tell its terms apart.
    """
    u, x, f = (np.asarray(a, dtype=float) for a in (u, travel, tensions))
    cols_all = _length_columns(u, wrist)
    nt = cols_all.shape[1]
    coef = np.zeros((nt, 5))
    rms, count = np.zeros(nt), np.zeros(nt)
    fitted: set[str] = set()
    for i in range(nt):
        label = wrist.tendons.labels[i]
        taut = f[:, i] >= min_tension
        if np.count_nonzero(taut) < 20:
            raise ConfigError(
                f"tendon {label} is taut in {np.count_nonzero(taut)} samples; "
                "the length map needs >= 20 (log a move that pulls every tendon)"
            )
        cols = cols_all[taut, i, :]
        # the bend terms in rad^2, the moment arm in m: compare each with the size of the bend
        size = np.sqrt(np.mean(cols**2, axis=0)) / np.array([wrist.tendons.radius, 1, 1, 1, 1])
        keep = np.flatnonzero((size > 0.01 * size[:4].max()) | (np.arange(5) == 4))
        if 0 not in keep:
            raise ConfigError(f"tendon {label}: the log does not bend the wrist")
        sub = cols[:, keep]
        s = x[taut, i] - f[taut, i] / tendon_stiffness
        scale = np.linalg.norm(sub, axis=0)
        cond = float(np.linalg.cond(sub / scale))
        if cond > LENGTH_CONDITION_MAX:
            raise ConfigError(
                f"tendon {label}: the log does not tell its moment arm from its bend "
                f"shortening (condition number {cond:.3g} > {LENGTH_CONDITION_MAX:g}; log "
                "bends of at least two sizes in each plane, held)"
            )
        c, *_ = np.linalg.lstsq(sub, s, rcond=None)
        coef[i, keep] = c
        fitted.update(LENGTH_TERMS[k] for k in keep)
        res = s - sub @ c
        rms[i], count[i] = math.sqrt(float(res @ res) / res.size), res.size
    terms = tuple(t for t in LENGTH_TERMS if t in fitted)
    return LengthMap(coef[:, 0], coef[:, 1:4], coef[:, 4], rms, count, terms)
