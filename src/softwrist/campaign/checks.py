"""The values of a campaign, checked before anything runs.

Every value a run can be given must build a valid plant with the rules of ``--plant-set`` and of
the wrist file: each is put through :func:`~softwrist.campaign.runs.run_wrists` (the function
every run builds its wrists with, so there is one copy of the rules), with each combination of
the study's true/false grid values:

* every value of a ``[grid]`` list;
* both ends of a ``uniform`` distribution;
* the lowest and the highest value a ``normal`` or ``lognormal`` distribution actually draws
  (its sample points are computed here, as the runs will compute them: the spec's run count is
  bounded by :data:`~softwrist.campaign.spec.MAX_RUNS`, so this stays a matter of seconds);
* then all the lows together and all the highs together (the coupled rules, such as a wrist
  left without moving mass).

A TAC study's values go through :func:`~softwrist.campaign.runs.tac_wrists` instead (the wrist
with the hand on, and the user's settings with their own ranges).

Each failure is a :class:`~softwrist.errors.ConfigError` of one line naming the key, the value
and the allowed range.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from dataclasses import dataclass

from softwrist.campaign.runs import run_wrists, tac_wrists
from softwrist.campaign.sampling import quantile, unit_points
from softwrist.campaign.spec import BOOL_PARAMETERS, CampaignSpec, StudySpec
from softwrist.errors import ConfigError

__all__ = ["CHECK_CHUNK", "check_values"]

#: Sample points drawn at a time by the check (the points do not depend on it; bigger than the
#: runs' chunk, since the check keeps only the extremes).
CHECK_CHUNK = 1 << 16


@dataclass(frozen=True)
class _Value:
    """A value a parameter takes, and how a message names where it comes from."""

    name: str
    value: float
    key: str  # e.g. "study[0].grid.kb"
    origin: str  # "" (a grid value) or e.g. " (drawn by normal = [0.1, 0.05], sample 3)"


def _drawn(spec: CampaignSpec, s: int, c: int) -> tuple[tuple[float, int], tuple[float, int]]:
    """The lowest and highest value distribution ``c`` of study ``s`` draws, with their
    sample indices."""
    study = spec.studies[s]
    dist = study.distributions[c][1]
    low, high = (float("inf"), -1), (float("-inf"), -1)
    for start in range(0, study.n_samples, CHECK_CHUNK):
        stop = min(start + CHECK_CHUNK, study.n_samples)
        x = quantile(dist, unit_points(study, spec.seed, s, start, stop)[:, c])
        i, j = int(x.argmin()), int(x.argmax())
        if x[i] < low[0]:
            low = (float(x[i]), start + i)
        if x[j] > high[0]:
            high = (float(x[j]), start + j)
    return low, high


def _distribution_values(spec: CampaignSpec, s: int) -> Iterator[_Value]:
    study = spec.studies[s]
    for c, (name, d) in enumerate(study.distributions):
        key = f"{study.prefix}distributions.{name}"
        text = f"{d.kind} = [{d.a:g}, {d.b:g}]"
        if d.kind == "uniform":
            yield _Value(name, d.a, key, f" (the low end of {text})")
            yield _Value(name, d.b, key, f" (the high end of {text})")
            continue
        for v, j in _drawn(spec, s, c):
            yield _Value(name, v, key, f" (drawn by {text}, sample {j})")


def _values(spec: CampaignSpec, s: int) -> list[_Value]:
    """Every numeric value of study ``s`` to check (module docstring)."""
    study = spec.studies[s]
    out = [
        _Value(name, float(v), f"{study.prefix}grid.{name}", "")
        for name, values in study.grid
        if name not in BOOL_PARAMETERS
        for v in values
    ]
    return out + list(_distribution_values(spec, s))


def _message(v: _Value, exc: ConfigError, flags: dict[str, bool]) -> str:
    """``KEY = VALUE (origin) [with FLAG = x]: reason``, the reason without the parameter's
    name and value again."""
    reason = str(exc).removeprefix(f"{v.name}={v.value!r}: ")
    head = f"{v.key} = {v.value:g}{v.origin}"
    head += "".join(f" with {k} = {str(b).lower()}" for k, b in flags.items())
    own = f"{v.name} = {v.value:g} "  # a factor's own range
    if reason.startswith(own):
        return f"{head} {reason.removeprefix(own)}"
    return f"{head}: {reason}"


def _flag_sets(study: StudySpec) -> list[dict[str, bool]]:
    """None set (the messages of a value wrong on its own name no flag), then every
    combination of the study's true/false grid values."""
    names = [k for k, _ in study.grid if k in BOOL_PARAMETERS]
    values = [[bool(x) for x in v] for k, v in study.grid if k in BOOL_PARAMETERS]
    combos = [dict(zip(names, c, strict=True)) for c in itertools.product(*values)]
    return [{}, *combos] if names else combos


def _build(study: StudySpec, values: list[tuple[str, float | bool]]) -> None:
    """Build what a run of ``study`` with ``values`` builds (ConfigError if it cannot)."""
    if study.tac is None:
        run_wrists(study.wrist, values)
    else:
        tac_wrists(study, values)


def _check_corners(study: StudySpec, values: list[_Value], flags: dict[str, bool]) -> None:
    """All lows together and all highs together (the coupled rules)."""
    by_name: dict[str, list[float]] = {}
    for v in values:
        by_name.setdefault(v.name, []).append(v.value)
    for pick in (min, max):
        corner = {k: pick(xs) for k, xs in by_name.items()}
        try:
            _build(study, [*flags.items(), *corner.items()])
        except ConfigError as exc:
            where = ", ".join(f"{k} = {x:g}" for k, x in corner.items())
            where += "".join(f", {k} = {str(b).lower()}" for k, b in flags.items())
            raise ConfigError(f"{study.prefix}the runs with {where}: {exc}") from None


def check_values(spec: CampaignSpec) -> None:
    """Raise ConfigError (naming the spec's source) unless every value of every study builds a
    valid plant (module docstring); runs nothing and writes nothing."""
    try:
        for s, study in enumerate(spec.studies):
            _check_study(spec, s, study)
    except ConfigError as exc:
        raise ConfigError(f"{spec.source}: {exc}" if spec.source else str(exc)) from None


def _check_study(spec: CampaignSpec, s: int, study: StudySpec) -> None:
    values = _values(spec, s)
    for flags in _flag_sets(study):
        for v in values:
            try:
                _build(study, [*flags.items(), (v.name, v.value)])
            except ConfigError as exc:
                raise ConfigError(_message(v, exc, flags)) from None
        _check_corners(study, values, flags)
