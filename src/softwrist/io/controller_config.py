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
from softwrist.errors import ConfigError
from softwrist.io.config import read_toml

__all__ = ["ReferenceSettings", "RunSettings", "load_controller", "save_controller"]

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
        if k == "m" and isinstance(v, list):
            v = tuple(v)
        out[keys[k]] = v
    return out


def load_controller(path: str | Path | None) -> RunSettings:
    """Load controller settings (None: the defaults that reproduce the paper)."""
    if path is None:
        return RunSettings()
    doc = read_toml(path)
    unknown = set(doc) - {"mpc", "inner", "reference", "plant"}
    if unknown:
        raise ConfigError(f"{path}: unknown table(s) {', '.join(sorted(unknown))}")
    try:
        kwargs = {**_pick(doc, "mpc", _MPC_KEYS), **_pick(doc, "inner", _INNER_KEYS)}
        ctrl = replace(IDMPCSettings(), **kwargs)
        ref_doc = _pick(
            doc, "reference", {"kind": "kind", "move_time_s": "move_time", "target_deg": "target"}
        )
        if "target" in ref_doc:
            ref_doc["target"] = math.radians(float(ref_doc["target"]))
        ref = replace(ReferenceSettings(), **ref_doc)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{path}: invalid value: {exc}") from None
    plant = doc.get("plant", {})
    if not isinstance(plant, dict):
        raise ConfigError(f"{path}: [plant] must be a table of NAME = VALUE")
    return RunSettings(ctrl, ref, tuple((str(k), str(v)) for k, v in plant.items()))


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
