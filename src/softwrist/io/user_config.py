"""A simulated user's settings from TOML (``softwrist tac --user FILE.toml``, docs/user.md).

The file holds the fields of :class:`~softwrist.simulation.user.user.UserSettings` at the top
level (``effort``, ``reach`` [rad], ``cocontraction``) and two tables, ``[emg]`` and
``[decoder]``, with the fields of :class:`~softwrist.simulation.user.emg.EMGSettings` and
:class:`~softwrist.simulation.user.decoder.DecoderSettings` (SI units, as their docstrings
say). A field left out keeps its default; every value is a finite number in its range. An
unknown key, a value that is not a number or one out of range raises a one-line
:class:`~softwrist.errors.ConfigError` naming the file and the field.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from softwrist.errors import ConfigError
from softwrist.io.config import read_toml
from softwrist.model.params import check_finite
from softwrist.simulation.user.decoder import DecoderSettings
from softwrist.simulation.user.emg import EMGSettings
from softwrist.simulation.user.user import UserSettings

__all__ = ["load_user", "user_from_dict"]

_TABLES: dict[str, type[EMGSettings] | type[DecoderSettings]] = {
    "emg": EMGSettings,
    "decoder": DecoderSettings,
}


def _numbers(table: str, data: Mapping[str, Any], allowed: tuple[str, ...]) -> dict[str, float]:
    out = {}
    for key, value in data.items():
        if key not in allowed:
            where = f"{table}.{key}" if table else key
            raise ConfigError(f"unknown key {where}; allowed: {', '.join(allowed)}")
        out[key] = check_finite(f"{table}.{key}" if table else f"user.{key}", value)
    return out


def user_from_dict(data: Mapping[str, Any]) -> UserSettings:
    """The :class:`UserSettings` of a parsed user file (module docstring)."""
    top = tuple(f.name for f in dataclasses.fields(UserSettings) if f.name not in _TABLES)
    parts: dict[str, Any] = {}
    for name, cls in _TABLES.items():
        table = data.get(name, {})
        if not isinstance(table, Mapping):
            raise ConfigError(f"[{name}] must be a table")
        fields = tuple(f.name for f in dataclasses.fields(cls))
        parts[name] = cls(**_numbers(name, table, fields))
    rest = {k: v for k, v in data.items() if k not in _TABLES}
    given: dict[str, Any] = _numbers("", rest, top)
    return UserSettings(**given, **parts)


def load_user(path: str | Path) -> UserSettings:
    """The user settings of the TOML file ``path`` (module docstring).

    Raises
    ------
    ConfigError
        ``"<path>: <what is wrong>"``, naming the field.
    """
    data = read_toml(path)
    try:
        return user_from_dict(data)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
