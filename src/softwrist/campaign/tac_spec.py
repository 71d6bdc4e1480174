"""The TAC kind of campaign study: a ``[tac]`` table, its user parameters and its trials.

A study with a ``[tac]`` table runs the Target Achievement Control test
(:mod:`softwrist.simulation.user.tac`) instead of the paper's motions: its runs are every
combination of

    grid point x sample point x plant x trial x design,

one row per trial. The table's keys (all optional):

* ``plants``: the physics, a list of ``cc`` and ``twin`` (default ``["cc"]``);
* ``trials``: trials per cell (default 12; the same targets in every cell, drawn from the
  spec's ``seed``, so cells differ only by their user and wrist);
* ``distances_deg`` (default ``[15, 25, 35]``, each in [0.5, 45]) and ``sizes_deg`` (default
  ``[5]``, each in [0.5, 20]): the targets' distances and radii [deg], as ``softwrist tac``;
* ``dwell_s`` (0.5, in [0, 10]) and ``timeout_s`` (4.0, in (0, 60], above the dwell) [s];
* ``user``: the base user, ``default`` or ``fast`` (``softwrist tac --user``).

The grid and the distributions may vary, beside the wrist's parameters (their names and range
rules, the plant only, the 0.4 kg hand on both), every field of
:class:`~softwrist.simulation.user.user.UserSettings` as ``user_FIELD`` (:data:`USER_PARAMETERS`:
``user_gain``, ``user_smoothing``, ``user_delay``, ``user_cv`` (the EMG's signal-dependent noise),
...), checked by the settings' own ranges.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from softwrist.campaign.names import name_list
from softwrist.errors import ConfigError
from softwrist.model.params import check_range
from softwrist.simulation.user.trials import TargetTrial
from softwrist.simulation.user.user import UserSettings, fast_user

__all__ = [
    "TAC_COLUMNS",
    "TAC_PLANTS",
    "USER_PARAMETERS",
    "TacSpec",
    "TacTrial",
    "parse_tac",
    "split_user",
    "user_settings",
]

#: Plants a TAC study runs on.
TAC_PLANTS = ("cc", "twin")
_USERS = ("default", "fast")
_NESTED = ("emg", "decoder")


def _user_fields() -> dict[str, tuple[str, str]]:
    """``user_FIELD`` -> (table, field) for every field of UserSettings ("" the top)."""
    out = {}
    for f in dataclasses.fields(UserSettings):
        if f.name in _NESTED:
            for g in dataclasses.fields(getattr(UserSettings(), f.name)):
                out[f"user_{g.name}"] = (f.name, g.name)
        else:
            out[f"user_{f.name}"] = ("", f.name)
    return out


_USER_FIELDS = _user_fields()
#: The user parameters a TAC study may vary (module docstring).
USER_PARAMETERS = tuple(_USER_FIELDS)
#: The columns of a TAC row beyond a campaign's: the trial's place in the trial set, the
#: target (ux*, uy*) [rad], completed, the completion time [s] (None: not completed), the path
#: efficiency [-] and the overshoot [% of the target's distance].
TAC_COLUMNS = ("trial", "tac_target_ux_rad", "tac_target_uy_rad", "tac_completed", "tac_time_s",
               "tac_path_efficiency", "tac_overshoot_pct")  # fmt: skip
_KEYS = ("plants", "trials", "distances_deg", "sizes_deg", "dwell_s", "timeout_s", "user")


@dataclass(frozen=True)
class TacSpec:
    """A study's ``[tac]`` table (module docstring); angles in rad, times in s."""

    plants: tuple[str, ...] = ("cc",)
    trials: int = 12
    distances: tuple[float, ...] = tuple(math.radians(d) for d in (15.0, 25.0, 35.0))
    sizes: tuple[float, ...] = (math.radians(5.0),)
    dwell: float = 0.5
    timeout: float = 4.0
    user: str = "default"

    def trial_set(self, seed: int) -> list[TargetTrial]:
        """The study's targets, the same in every cell: :func:`~.tac.tac_trials` from ``seed``."""
        from softwrist.simulation.user.tac import tac_trials

        rng = np.random.default_rng(seed)
        return tac_trials(rng, self.trials, self.distances, self.sizes, self.dwell, self.timeout)


@dataclass(frozen=True)
class TacTrial:
    """What a TAC run adds to a campaign run: its plant, its trial's index and the trial."""

    plant: str
    index: int
    trial: TargetTrial


def _degrees(field: str, v: Any, low: float, high: float) -> tuple[float, ...]:
    if not isinstance(v, list) or not v:
        raise ConfigError(f"{field} = {v!r} must be a non-empty list of degrees")
    out = []
    for x in v:
        if isinstance(x, bool) or not isinstance(x, int | float):
            raise ConfigError(f"{field} = {v!r} must be a list of numbers [deg]")
        check_range(field, float(x), low, high, unit="deg")
        out.append(math.radians(float(x)))
    if len(set(out)) != len(out):
        raise ConfigError(f"{field} = {v!r} repeats a value")
    return tuple(out)


def _seconds(field: str, v: Any, low: float, high: float, low_open: bool) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ConfigError(f"{field} = {v!r} must be a number [s]")
    check_range(field, float(v), low, high, low_open=low_open, unit="s")
    return float(v)


def parse_tac(field: str, doc: Any) -> TacSpec:
    """The :class:`TacSpec` of a ``[tac]`` table named ``field`` (e.g. ``study[0].tac``)."""
    if not isinstance(doc, Mapping):
        raise ConfigError(f"{field} must be a table of {', '.join(_KEYS)}")
    for key in doc:
        if key not in _KEYS:
            raise ConfigError(f"unknown key {field}.{key}; allowed: {', '.join(_KEYS)}")
    plants = name_list(f"{field}.plants", doc.get("plants", ["cc"]), TAC_PLANTS, "plant")
    trials = doc.get("trials", 12)
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ConfigError(f"{field}.trials = {trials!r} must be a positive integer")
    base = TacSpec()
    dist = _degrees(f"{field}.distances_deg", doc.get("distances_deg", [15, 25, 35]), 0.5, 45.0)
    sizes = _degrees(f"{field}.sizes_deg", doc.get("sizes_deg", [5]), 0.5, 20.0)
    dwell = _seconds(f"{field}.dwell_s", doc.get("dwell_s", base.dwell), 0.0, 10.0, False)
    timeout = _seconds(f"{field}.timeout_s", doc.get("timeout_s", base.timeout), 0.0, 60.0, True)
    if not timeout > dwell:
        raise ConfigError(f"{field}.timeout_s = {timeout:g} must exceed dwell_s = {dwell:g}")
    user = doc.get("user", "default")
    if user not in _USERS:
        raise ConfigError(f"{field}.user = {user!r}; allowed: {', '.join(_USERS)}")
    return TacSpec(plants, trials, dist, sizes, dwell, timeout, str(user))


def split_user(
    values: Iterable[tuple[str, Any]],
) -> tuple[list[tuple[str, Any]], dict[str, float]]:
    """A run's parameter values split into the wrist's (in order) and the user's."""
    wrist, user = [], {}
    for name, v in values:
        if name in _USER_FIELDS:
            user[name] = float(v)
        else:
            wrist.append((name, v))
    return wrist, user


def user_settings(base: str, values: Mapping[str, float]) -> UserSettings:
    """The user ``base`` (``default`` or ``fast``) with the ``user_FIELD`` ``values``; each
    is checked by the settings' own ranges (ConfigError naming the field)."""
    user = fast_user() if base == "fast" else UserSettings()
    top: dict[str, float] = {}
    nested: dict[str, dict[str, float]] = {k: {} for k in _NESTED}
    for name, v in values.items():
        table, key = _USER_FIELDS[name]
        (nested[table] if table else top)[key] = float(v)
    changes: dict[str, Any] = dict(top)
    changes |= {k: dataclasses.replace(getattr(user, k), **nested[k]) for k in _NESTED}
    return dataclasses.replace(user, **changes)
