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
from softwrist.io.logs import read_table
from softwrist.model.dynamics import damping_coefficient
from softwrist.model.params import WristParams
from softwrist.model.planar import planar_terms

__all__ = [
    "IdentificationResult",
    "LengthMap",
    "TrajectoryLog",
    "fit_length_map",
    "fitted_wrist",
    "identify",
    "read_log",
]

FloatArray = NDArray[np.float64]
REQUIRED = ("t", "alpha", "gamma")
#: Speed [rad/s] below which the friction's sign is smoothed (tanh(a' / FRICTION_SPEED)).
FRICTION_SPEED = 0.05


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
    dropped: int = 0
    """Incomplete rows left out at the end of the file (a crash while it was written)."""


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
    (a crash while logging) are dropped and counted in :attr:`TrajectoryLog.dropped`; any
    other bad row, a file that is not UTF-8 text, or fewer than 20 finite samples raise
    ConfigError.
    """
    table = read_table(path)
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
    return TrajectoryLog(data[:, 0], data[:, 1], data[:, 2], data[:, 3:], table.dropped)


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


def fitted_wrist(wrist: WristParams, fit: IdentificationResult) -> WristParams:
    """``wrist`` with the fitted kb, damping ratio, tendon radius and payload mass."""
    p = replace(wrist, stiffness=fit.stiffness)
    if fit.payload_mass is not None and wrist.payload is not None:
        p = replace(p, payload=replace(wrist.payload, mass=fit.payload_mass))
    p = replace(p, tendons=replace(p.tendons, radius=wrist.tendons.radius * fit.moment_arm_scale))
    beta1 = damping_coefficient(replace(p, damping_ratio=1.0))
    return replace(p, damping_ratio=max(fit.damping / beta1, 0.0))


@dataclass(frozen=True)
class LengthMap:
    """Per-tendon length map: tendon i's shortening at the bend u = (ux, uy) [rad],

        s_i(u) = rho_i r (ux cos phi_i + uy sin phi_i) + kxx_i ux^2 + kyy_i uy^2 + kxy_i ux uy,

    the constant-curvature B^T u scaled by rho_i, plus the shortening a tendon gets from the
    bend alone, a quadratic form (a chain of discs shortens every tendon by its chords: in a
    hinge plane by l alpha^2 / (8 N^2) for N equal gaps, whatever the tendon's azimuth; out of
    the hinge planes a Cardan pair adds a cross term that depends on the azimuth).

    Attributes
    ----------
    rho : ndarray, shape (N_t,)
        Moment-arm scale of each tendon [-].
    kappa : ndarray, shape (N_t, 3)
        Bend shortening of each tendon (kxx, kyy, kxy) [m / rad^2].
    residual_rms : ndarray, shape (N_t,)
        RMS of each tendon's fit residual [m].
    samples : ndarray, shape (N_t,)
        Taut samples used per tendon.
    """

    rho: FloatArray
    kappa: FloatArray
    residual_rms: FloatArray
    samples: FloatArray

    def shortening(self, u: FloatArray, wrist: WristParams) -> FloatArray:
        """s_i(u) [m], shape (..., N_t), for bends u of shape (..., 2) [rad]."""
        u = np.asarray(u, dtype=float)
        phi = np.asarray(wrist.tendons.angles)
        cc = wrist.tendons.radius * (u[..., :1] * np.cos(phi) + u[..., 1:] * np.sin(phi))
        quad = np.stack([u[..., 0] ** 2, u[..., 1] ** 2, u[..., 0] * u[..., 1]], axis=-1)
        return np.asarray(self.rho * cc + quad @ self.kappa.T)


def fit_length_map(
    u: FloatArray,
    travel: FloatArray,
    tensions: FloatArray,
    tendon_stiffness: float,
    wrist: WristParams,
    min_tension: float = 0.5,
) -> LengthMap:
    """Fit the :class:`LengthMap` from logged bends, motor travels and tendon tensions.

    On a taut series-elastic tendon F_i = k_t (x_i - s_i), so each sample with F_i >=
    ``min_tension`` gives s_i = x_i - F_i / k_t; rho_i and kappa_i are its least-squares fit
    (minus a slack: a constant offset of the travel is fitted and dropped).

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
        If a tendon has too few taut samples, or they do not tell rho from kappa.
    """
    u, x, f = (np.asarray(a, dtype=float) for a in (u, travel, tensions))
    phi = np.asarray(wrist.tendons.angles)
    nt = phi.size
    rho, rms, count = np.zeros(nt), np.zeros(nt), np.zeros(nt)
    kappa = np.zeros((nt, 3))
    for i in range(nt):
        taut = f[:, i] >= min_tension
        if np.count_nonzero(taut) < 20:
            raise ConfigError(
                f"tendon {wrist.tendons.labels[i]} is taut in {np.count_nonzero(taut)} samples; "
                "the length map needs >= 20 (log a move that pulls every tendon)"
            )
        ut = u[taut]
        cols = np.column_stack(
            [wrist.tendons.radius * (ut[:, 0] * np.cos(phi[i]) + ut[:, 1] * np.sin(phi[i])),
             ut[:, 0] ** 2, ut[:, 1] ** 2, ut[:, 0] * ut[:, 1], np.ones(ut.shape[0])]
        )  # fmt: skip
        s = x[taut, i] - f[taut, i] / tendon_stiffness
        scale = np.linalg.norm(cols, axis=0)
        if np.any(scale == 0) or np.linalg.cond(cols / scale) > 1e8:
            raise ConfigError(
                f"tendon {wrist.tendons.labels[i]}: the log does not tell its moment arm from "
                "its bend shortening (log bends of several sizes)"
            )
        coef, *_ = np.linalg.lstsq(cols, s, rcond=None)
        rho[i], kappa[i] = coef[0], coef[1:4]
        res = s - cols @ coef
        rms[i], count[i] = math.sqrt(float(res @ res) / res.size), res.size
    return LengthMap(rho, kappa, rms, count)
