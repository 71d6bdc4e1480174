"""Settings of the linear MPC, in the MATLAB MPC Toolbox standard form.

:class:`MPCSettings` holds what ``mpc(plant, Ts, p, m, W, MV, OV)`` holds in MATLAB, with MATLAB's
defaults where nothing is given. It is validated in ``__post_init__`` without knowing the
plant; :meth:`MPCSettings.resolve` then checks the channel counts ``ny``/``nu`` and expands every
weight, scale and bound to arrays (:class:`ResolvedSettings`).

Shapes of the user-facing values:

* a weight is a scalar (all channels, all steps), a per-channel vector ``(n,)`` or a
  per-horizon-step array ``(p, n)``. Output weights row ``i`` applies to ``y(k+i+1)``; MV and
  MV-rate weights row ``i`` apply to ``u(k+i)`` / ``du(k+i)``;
* a scale factor, bound or ECR is a scalar or a per-channel vector ``(n,)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from softwrist.errors import ConfigError
from softwrist.model.params import check_bool, check_int, check_range

__all__ = ["ChannelValue", "MPCSettings", "ResolvedSettings", "WeightValue", "blocks_from_horizon"]

FloatArray = NDArray[np.float64]

#: Physical ranges of the horizons and rates: a sample time of 1 ms to 1 s, a prediction
#: horizon of at most 200 steps (the condensed QP grows as p^2) and at most 10^5 active-set
#: iterations per solve.
TS_RANGE = (1e-3, 1.0)
MAX_HORIZON = 200
MAX_ITER = 100_000
#: Largest weight, ECR or scale factor (the QP's conditioning is lost long before).
MAX_WEIGHT = 1e8
ChannelValue = float | tuple[float, ...]
"""A scalar or a per-channel tuple (the normalised form stored in :class:`MPCSettings`)."""
WeightValue = float | tuple[float, ...] | tuple[tuple[float, ...], ...]
"""A scalar, a per-channel tuple or a per-step tuple of per-channel tuples."""

_CHANNEL_FIELDS = ("scale_y", "scale_u", "y_min", "y_max", "u_min", "u_max", "du_min", "du_max")
_ECR_FIELDS = ("ecr_y_min", "ecr_y_max", "ecr_u_min", "ecr_u_max", "ecr_du_min", "ecr_du_max")
_WEIGHT_FIELDS = ("weight_y", "weight_u", "weight_du")


def blocks_from_horizon(m: int | Sequence[int], p: int) -> tuple[int, ...]:
    """Move-blocking vector of a control horizon (MATLAB semantics).

    An integer ``m`` means ``m`` free moves at steps ``0..m-1``: blocks ``(1, ..., 1, p-m+1)``.
    A sequence is returned as is (it must hold positive integers summing to ``p``). The MV is
    constant inside each block and held after the last move.

    Parameters
    ----------
    m : int or sequence of int
        Control horizon or blocking vector.
    p : int
        Prediction horizon (number of steps).

    Returns
    -------
    tuple of int, length m (number of free moves)
        Block lengths [steps], summing to ``p``.
    """
    if isinstance(m, int | np.integer):
        return (1,) * (int(m) - 1) + (p - int(m) + 1,)
    return tuple(int(b) for b in m)


def _normalise(name: str, value: object, allow_2d: bool) -> WeightValue:
    """Convert a scalar/sequence/array to float or nested tuples; raise ConfigError if invalid."""
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{name} must be numeric, got {value!r}") from exc
    if arr.ndim > (2 if allow_2d else 1) or arr.size == 0:
        kind = "a scalar, a vector (n,) or an array (p, n)" if allow_2d else "a scalar or (n,)"
        raise ConfigError(f"{name} must be {kind}, got shape {arr.shape}")
    if np.isnan(arr).any():
        raise ConfigError(f"{name} must not contain NaN, got {value!r}")
    if arr.ndim == 0:
        return float(arr)
    if arr.ndim == 1:
        return tuple(float(v) for v in arr)
    return tuple(tuple(float(v) for v in row) for row in arr)


@dataclass(frozen=True)
class MPCSettings:
    """Linear-MPC settings (MATLAB MPC Toolbox standard form and defaults).

    Cost (MATLAB's standard cost; ``s`` are scale factors, ``w`` weights)::

        J = sum_{i=1..p} sum_j (w^y_{i,j} / s^y_j (r_j(k+i) - y_j(k+i)))^2
          + sum_{i=0..p-1} sum_j (w^u_{i,j} / s^u_j (u_j(k+i) - u_target_j))^2
          + sum_{i=0..p-1} sum_j (w^du_{i,j} / s^u_j du_j(k+i))^2 + rho_eps eps^2

    Constraints, with one scalar slack ``eps >= 0`` shared by all softened bounds and ``V`` the
    equal-concern-for-relaxation (ECR) values (0 = hard), as MATLAB writes them after dividing
    by the scale factor::

        y_min - eps V^y_min s^y <= y(k+i) <= y_max + eps V^y_max s^y,   i = 1..p
        u_min - eps V^u_min s^u <= u(k+i) <= u_max + eps V^u_max s^u,   i = 0..p-1
        du_min - eps V^du_min s^u <= du(k+i) <= du_max + eps V^du_max s^u

    Attributes
    ----------
    Ts : float
        Sample time [s], 1 ms to 1 s.
    p : int
        Prediction horizon [steps], 1..200 (MATLAB default 10).
    m : int or tuple of int
        Control horizon: number of free moves ``1 <= m <= p`` (default 2) or a blocking vector
        of positive integers summing to ``p``.
    weight_y, weight_u, weight_du : float, (n,) or (p, n)
        Output (default 1), MV (default 0) and MV-rate (default 0.1) weights, all >= 0.
    scale_y, scale_u : float or (n,)
        Output and MV scale factors, > 0 (default 1); weights are divided by them.
    y_min, y_max, u_min, u_max : float or (n,)
        Output and MV bounds in engineering units (default unbounded), ``min <= max``.
    du_min, du_max : float or (n,)
        MV-rate bounds per step (default unbounded), ``du_min <= 0 <= du_max`` so that holding
        the MV is always allowed.
    ecr_y_min, ecr_y_max : float or (n,)
        ECR of the output bounds, >= 0 (default 1: soft).
    ecr_u_min, ecr_u_max, ecr_du_min, ecr_du_max : float or (n,)
        ECR of the MV and MV-rate bounds, >= 0 (default 0: hard).
    rho_eps : float
        Slack weight, > 0 (default 1e5).
    preview : bool
        True: the reference over the horizon ``r(k+1..k+p)`` is used; False: the current
        reference is held over the horizon.
    estimator : bool
        True: MATLAB's default offset-free estimator (output-disturbance integrators and a
        steady-state Kalman filter); False: a Kalman filter on the plant model alone.
    max_iter : int
        Active-set iteration cap per QP solve, 1..100000.
    primal_tol : float
        DAQP primal feasibility tolerance, > 0 (default 1e-9).

    Raises
    ------
    ConfigError
        On any invalid value; the message names the field, the value and the allowed range.
    """

    Ts: float
    p: int = 10
    m: int | tuple[int, ...] = 2
    weight_y: WeightValue = 1.0
    weight_u: WeightValue = 0.0
    weight_du: WeightValue = 0.1
    scale_y: ChannelValue = 1.0
    scale_u: ChannelValue = 1.0
    y_min: ChannelValue = -math.inf
    y_max: ChannelValue = math.inf
    u_min: ChannelValue = -math.inf
    u_max: ChannelValue = math.inf
    du_min: ChannelValue = -math.inf
    du_max: ChannelValue = math.inf
    ecr_y_min: ChannelValue = 1.0
    ecr_y_max: ChannelValue = 1.0
    ecr_u_min: ChannelValue = 0.0
    ecr_u_max: ChannelValue = 0.0
    ecr_du_min: ChannelValue = 0.0
    ecr_du_max: ChannelValue = 0.0
    rho_eps: float = 1e5
    preview: bool = True
    estimator: bool = True
    max_iter: int = 1000
    primal_tol: float = 1e-9

    def __post_init__(self) -> None:
        self._check_scalars()
        self._check_horizons()
        for name in _WEIGHT_FIELDS + _CHANNEL_FIELDS + _ECR_FIELDS:
            value = _normalise(name, getattr(self, name), allow_2d=name in _WEIGHT_FIELDS)
            object.__setattr__(self, name, value)
        for name in _WEIGHT_FIELDS + _ECR_FIELDS:
            _check_range(name, getattr(self, name), 0.0, strict=False)
        for name in ("scale_y", "scale_u"):
            _check_range(name, getattr(self, name), 0.0, strict=True)
        for name in _WEIGHT_FIELDS:
            arr = np.array(getattr(self, name))
            if arr.ndim == 2 and arr.shape[0] != self.p:
                raise ConfigError(
                    f"{name} per-step array must have p = {self.p} rows, got {arr.shape}"
                )
        for lo, hi in (("y_min", "y_max"), ("u_min", "u_max"), ("du_min", "du_max")):
            _check_order(lo, getattr(self, lo), hi, getattr(self, hi))
        if np.any(np.array(self.du_max) < 0) or np.any(np.array(self.du_min) > 0):
            raise ConfigError(
                f"du_min must be <= 0 and du_max >= 0, got du_min={self.du_min!r}, "
                f"du_max={self.du_max!r}"
            )

    def _check_scalars(self) -> None:
        """Validate ``Ts``, ``rho_eps``, ``max_iter``, ``primal_tol`` and the flags."""
        check_range("Ts", self.Ts, TS_RANGE[0], TS_RANGE[1], unit="s")
        check_range("rho_eps", self.rho_eps, 0.0, 1e10, low_open=True)
        check_range("primal_tol", self.primal_tol, 0.0, 1e-3, low_open=True)
        check_int("max_iter", self.max_iter, 1, MAX_ITER)
        for name in ("preview", "estimator"):
            check_bool(name, getattr(self, name))

    def _check_horizons(self) -> None:
        """Validate ``p`` and the control horizon / blocking vector ``m``."""
        check_int("p", self.p, 1, MAX_HORIZON)
        p, m = self.p, self.m
        if isinstance(m, bool):
            raise ConfigError(f"m (control horizon) must be an int or a tuple of ints, got {m!r}")
        if isinstance(m, int | np.integer):
            if not 1 <= m <= p:
                raise ConfigError(f"m (control horizon) must satisfy 1 <= m <= p = {p}, got {m}")
            object.__setattr__(self, "m", int(m))
            return
        try:
            blocks = tuple(m)
        except TypeError as exc:
            raise ConfigError(f"m must be an int or a blocking vector, got {m!r}") from exc
        if not blocks or any(
            not isinstance(b, int | np.integer) or isinstance(b, bool) or b < 1 for b in blocks
        ):
            raise ConfigError(f"m (blocking vector) must hold positive integers, got {m!r:.60}")
        if sum(blocks) != p:
            raise ConfigError(
                f"m (blocking vector of {len(blocks)} blocks) must sum to p = {p}, got "
                f"{sum(blocks)}"
            )
        object.__setattr__(self, "m", tuple(int(b) for b in blocks))

    @property
    def blocks(self) -> tuple[int, ...]:
        """Move-blocking vector (block lengths [steps], summing to ``p``)."""
        return blocks_from_horizon(self.m, self.p)

    @property
    def n_moves(self) -> int:
        """Number of free moves (length of :attr:`blocks`)."""
        return len(self.blocks)

    def resolve(self, ny: int, nu: int) -> ResolvedSettings:
        """Check the channel counts and expand every value to arrays.

        Parameters
        ----------
        ny, nu : int
            Numbers of outputs and MVs of the plant.

        Returns
        -------
        ResolvedSettings
            Weights (p, ny)/(p, nu), scales, bounds and ECRs (ny,)/(nu,).

        Raises
        ------
        ConfigError
            If a per-channel value has the wrong length.
        """
        out: dict[str, FloatArray] = {}
        for name in _WEIGHT_FIELDS + _CHANNEL_FIELDS + _ECR_FIELDS:
            n = ny if ("_y" in name or name.startswith("y_")) else nu
            value = getattr(self, name)
            if name in _WEIGHT_FIELDS:
                out[name] = _expand_weight(name, value, self.p, n)
            else:
                out[name] = _expand_channel(name, value, n)
        return ResolvedSettings(**out)


def _check_range(name: str, value: WeightValue, bound: float, strict: bool) -> None:
    """Raise ConfigError unless every element of ``value`` is in ``[bound, MAX_WEIGHT]``
    (``(bound, MAX_WEIGHT]`` if strict)."""
    arr = np.atleast_1d(np.array(value, dtype=np.float64)).ravel()
    bad = ((arr <= bound) if strict else (arr < bound)) | ~(arr <= MAX_WEIGHT)
    if bad.any():
        lo = "(" if strict else "["
        raise ConfigError(
            f"{name} = {value!r} is out of range; allowed {lo}{bound:g}, {MAX_WEIGHT:g}]"
        )


def _check_order(lo_name: str, lo: WeightValue, hi_name: str, hi: WeightValue) -> None:
    """Raise ConfigError unless ``lo <= hi`` elementwise (scalars broadcast)."""
    a, b = np.atleast_1d(np.array(lo)), np.atleast_1d(np.array(hi))
    if a.size != b.size and 1 not in (a.size, b.size):
        raise ConfigError(f"{lo_name} {lo!r} and {hi_name} {hi!r} have different lengths")
    if np.any(a > b):
        raise ConfigError(f"{lo_name} must be <= {hi_name}, got {lo_name}={lo!r}, {hi_name}={hi!r}")


def _expand_weight(name: str, value: WeightValue, p: int, n: int) -> FloatArray:
    """Expand a scalar / (n,) / (p, n) weight to a (p, n) array."""
    arr = np.array(value, dtype=np.float64)
    if arr.ndim == 1 and arr.shape[0] != n:
        raise ConfigError(f"{name} per-channel vector must have {n} entries, got {arr.shape[0]}")
    if arr.ndim == 2 and arr.shape[1] != n:
        raise ConfigError(f"{name} per-step array must have shape ({p}, {n}), got {arr.shape}")
    return np.broadcast_to(arr, (p, n)).copy()


def _expand_channel(name: str, value: WeightValue, n: int) -> FloatArray:
    """Expand a scalar / (n,) value to an (n,) array."""
    arr = np.atleast_1d(np.array(value, dtype=np.float64))
    if arr.size not in (1, n):
        raise ConfigError(f"{name} must be a scalar or have {n} entries, got {arr.size}")
    return np.broadcast_to(arr, (n,)).copy()


@dataclass(frozen=True, eq=False)
class ResolvedSettings:
    """Settings expanded to arrays for a plant with ``ny`` outputs and ``nu`` MVs.

    Attributes
    ----------
    weight_y : ndarray, shape (p, ny)
    weight_u, weight_du : ndarray, shape (p, nu)
    scale_y, y_min, y_max, ecr_y_min, ecr_y_max : ndarray, shape (ny,)
    scale_u, u_min, u_max, du_min, du_max, ecr_u_min, ecr_u_max, ecr_du_min, ecr_du_max :
        ndarray, shape (nu,)
    """

    weight_y: FloatArray
    weight_u: FloatArray
    weight_du: FloatArray
    scale_y: FloatArray
    scale_u: FloatArray
    y_min: FloatArray
    y_max: FloatArray
    u_min: FloatArray
    u_max: FloatArray
    du_min: FloatArray
    du_max: FloatArray
    ecr_y_min: FloatArray
    ecr_y_max: FloatArray
    ecr_u_min: FloatArray
    ecr_u_max: FloatArray
    ecr_du_min: FloatArray
    ecr_du_max: FloatArray
