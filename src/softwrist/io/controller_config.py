"""Controller and run settings to and from TOML (``--controller CTRL.toml``).

Tables: ``[mpc]`` (outer loop), ``[inner]`` (feedback linearisation and tendons) and
``[reference]`` (the move). Keys carry units in their names. Missing keys keep the defaults,
which reproduce the paper's simulation (docs/model.md Section 9.1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import tomli_w

from softwrist.control.inverse_dynamics import IDMPCSettings
from softwrist.control.mpc_settings import MAX_HORIZON
from softwrist.control.reference import REFERENCE_KINDS
from softwrist.errors import ConfigError
from softwrist.io.config import apply_overrides, read_toml
from softwrist.model.params import WristParams, check_bool, check_finite, check_int, check_range

__all__ = ["ReferenceSettings", "RunSettings", "load_controller", "save_controller"]

_NUMBER, _INT, _BOOL, _STR, _HORIZON = "number", "integer", "bool", "string", "horizon"
#: The TOML type of every key (anything else is rejected naming the key).
_TYPES = {
    "p": _INT, "max_iter": _INT, "m": _HORIZON, "preview": _BOOL, "estimator": _BOOL,
    "linearization": _STR, "kind": _STR,
}  # fmt: skip
#: Longest move [s] and largest target [deg] of the reference.
MAX_MOVE_TIME = 600.0
MAX_TARGET_DEG = 90.0

_MPC_KEYS = {
    "Ts_s": "Ts",
    "p": "p",
    "m": "m",
    "weight_alpha": "weight_alpha",
    "weight_alpha_dot": "weight_alpha_dot",
    "weight_dv": "weight_dv",
    "weight_v": "weight_v",
    "scale_alpha_rad": "scale_alpha",
    "scale_alpha_dot_rad_s": "scale_alpha_dot",
    "scale_v_rad_s2": "scale_v",
    "alpha_max_rad": "alpha_max",
    "ecr_alpha": "ecr_alpha",
    "dv_max_rad_s2": "dv_max",
    "rho_eps": "rho_eps",
    "preview": "preview",
    "estimator": "estimator",
    "max_iter": "max_iter",
}
_INNER_KEYS = {"linearization": "linearization", "pretension_N": "pretension"}


@dataclass(frozen=True)
class ReferenceSettings:
    """The move: kind, move time [s], target [deg at the user's edge, rad inside]."""

    kind: str = "quintic"
    move_time: float = 1.3
    target: float = math.radians(35.0)

    def __post_init__(self) -> None:
        if self.kind not in REFERENCE_KINDS or self.kind == "table":
            allowed = ", ".join(k for k in REFERENCE_KINDS if k != "table")
            raise ConfigError(f"reference.kind = {self.kind!r} is unknown; allowed: {allowed}")
        check_range("reference.move_time_s", self.move_time, 0.0, MAX_MOVE_TIME,
                    low_open=True, unit="s")  # fmt: skip
        limit = math.radians(MAX_TARGET_DEG)
        if not -limit <= check_finite("reference.target_deg", self.target) <= limit:
            raise ConfigError(
                f"reference.target_deg = {math.degrees(self.target):g} deg is out of range; "
                f"allowed [-{MAX_TARGET_DEG:g}, {MAX_TARGET_DEG:g}] deg"
            )


@dataclass(frozen=True)
class RunSettings:
    """Everything a controller file sets."""

    controller: IDMPCSettings = field(default_factory=IDMPCSettings)
    reference: ReferenceSettings = field(default_factory=ReferenceSettings)
    plant: tuple[tuple[str, str], ...] = ()
    """``[plant]`` overrides NAME = VALUE of the simulated wrist only (like ``--plant-set``)."""


def _pick(doc: dict[str, Any], table: str, keys: dict[str, str]) -> dict[str, Any]:
    data = doc.get(table, {})
    if not isinstance(data, dict):
        raise ConfigError(f"[{table}] must be a table")
    out = {}
    for k, v in data.items():
        if k not in keys:
            raise ConfigError(f"unknown key {table}.{k}; allowed: {', '.join(keys)}")
        out[keys[k]] = _typed(f"[{table}] {k}", _TYPES.get(k, _NUMBER), v)
    return out


def _typed(name: str, kind: str, v: Any) -> Any:
    """``v`` if it has the TOML type ``kind`` (a blocking vector as a tuple), else ConfigError."""
    if kind == _HORIZON and isinstance(v, list):
        return tuple(check_int(f"{name}[{i}]", b, 1, MAX_HORIZON) for i, b in enumerate(v))
    if kind in (_INT, _HORIZON):
        if isinstance(v, bool) or not isinstance(v, int):
            raise ConfigError(f"{name} = {v!r} is not an integer")
        return v  # the settings dataclass checks the range
    if kind == _BOOL:
        return check_bool(name, v)
    if kind == _STR:
        if not isinstance(v, str):
            raise ConfigError(f"{name} = {v!r} must be a string")
        return v
    return check_finite(name, v)


def _one_field(default: Any, name: str, value: Any, key: str) -> None:
    """Raise ConfigError naming the file's ``key`` if ``default`` with ``name = value`` fails."""
    try:
        replace(default, **{name: value})
    except ConfigError as exc:
        msg = str(exc)
        for head in (f"{name} = ", f"{name} "):
            if msg.startswith(head):
                raise ConfigError(f"{key} = {msg[len(head):]}" if head.endswith("= ")
                                  else f"{key} {msg[len(head):]}") from None  # fmt: skip
        raise ConfigError(f"{key} = {value!r}: {msg}") from None


def _plant_value(name: str, v: Any) -> str:
    """A ``[plant]`` value as the text of ``--plant-set`` (a TOML bool or number)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    raise ConfigError(f"{name} = {v!r} must be a number (true or false for gravity_on)")


def load_controller(path: str | Path | None) -> RunSettings:
    """Load controller settings (None: the defaults that reproduce the paper)."""
    if path is None:
        return RunSettings()
    doc = read_toml(path)
    unknown = set(doc) - {"mpc", "inner", "reference", "plant"}
    if unknown:
        raise ConfigError(f"{path}: unknown table(s) {', '.join(sorted(unknown))}")
    try:
        kwargs: dict[str, Any] = {}
        for table, keys in (("mpc", _MPC_KEYS), ("inner", _INNER_KEYS)):
            picked = _pick(doc, table, keys)
            back = {v: k for k, v in keys.items()}
            for name, value in picked.items():  # each value alone first: the error names it
                _one_field(IDMPCSettings(), name, value, f"[{table}] {back[name]}")
            kwargs |= picked
        ctrl = replace(IDMPCSettings(), **kwargs)
        ref_doc = _pick(
            doc, "reference", {"kind": "kind", "move_time_s": "move_time", "target_deg": "target"}
        )
        if "target" in ref_doc:
            ref_doc["target"] = math.radians(ref_doc["target"])
        ref = replace(ReferenceSettings(), **ref_doc)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{path}: invalid value: {exc}") from None
    plant = doc.get("plant", {})
    if not isinstance(plant, dict):
        raise ConfigError(f"{path}: [plant] must be a table of NAME = VALUE")
    try:
        overrides = tuple((str(k), _plant_value(k, v)) for k, v in plant.items())
        apply_overrides(WristParams(), dict(overrides))  # names and values checked here
    except ConfigError as exc:
        raise ConfigError(f"{path}: [plant] {exc}") from None
    return RunSettings(ctrl, ref, overrides)


def save_controller(settings: RunSettings, path: str | Path) -> None:
    """Write controller settings as TOML (readable by :func:`load_controller`)."""
    c = settings.controller
    back = {v: k for k, v in _MPC_KEYS.items()}
    mpc = {back[f.name]: getattr(c, f.name) for f in fields(c) if f.name in back}
    mpc["m"] = list(c.m) if isinstance(c.m, tuple) else c.m
    doc = {
        "mpc": mpc,
        "inner": {"linearization": c.linearization, "pretension_N": c.pretension},
        "reference": {
            "kind": settings.reference.kind,
            "move_time_s": settings.reference.move_time,
            "target_deg": math.degrees(settings.reference.target),
        },
    }
    Path(path).write_text("# softwrist controller settings (ID-MPC)\n" + tomli_w.dumps(doc))
