"""A spec's list of names (designs, plants): one checker of its shape and its names."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from softwrist.errors import ConfigError

__all__ = ["name_list"]


def name_list(field: str, value: Any, allowed: Sequence[str], kind: str,
              also: str = "") -> tuple[str, ...]:  # fmt: skip
    """``value`` (a name or a non-empty list of names, none repeated, each of ``allowed``) as a
    tuple; else a one-line ConfigError naming ``field`` (``kind``: what a name is, ``also``:
    what else the field takes, as the message says it)."""
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not value:
        raise ConfigError(f"{field} = {value!r} must be a list of {kind}s{also}")
    for d in value:
        if d not in allowed:
            raise ConfigError(f"{field}: unknown {kind} {d!r}; allowed: {', '.join(allowed)}")
    if len(set(value)) != len(value):
        raise ConfigError(f"{field} = {value!r} repeats a {kind}")
    return tuple(value)
