"""A campaign specification: designs, plant, motions and parameter space, from TOML.

A spec is one study or a list of ``[[study]]`` tables; every key a study does not set is taken
from the top of the file. A study's runs are every combination of

    grid point x sample point x motion x design,

where the grid is the Cartesian product of ``[grid]`` lists and the sample points are ``n`` draws
of the ``[distributions]`` (``[sample] method``: ``random`` Monte Carlo, ``sobol`` or ``lhs``
space-filling designs from :mod:`scipy.stats.qmc`, or ``saltelli`` for Sobol indices).

Parameters (plant only unless said otherwise): every name of
:data:`~softwrist.io.config.OVERRIDE_ALIASES` (an absolute value), ``stiffness_scale`` (plant
stiffness = model stiffness x value), ``inertia_scale`` (every moving mass and inertia of the
plant x value) and ``hand`` (true: the 0.4 kg hand on the plant *and* the controller's model).

A study with a ``[tac]`` table runs the TAC test instead of the motions, one run per trial,
and may also vary the simulated user (:mod:`~softwrist.campaign.tac_spec`).

Every error is a :class:`~softwrist.errors.ConfigError` of one line naming the field.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import os
import shutil
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from softwrist.campaign.names import name_list
from softwrist.campaign.tac_spec import USER_PARAMETERS, TacSpec, parse_tac
from softwrist.errors import ConfigError
from softwrist.io.config import OVERRIDE_ALIASES, PRESETS, load_wrist, read_toml
from softwrist.model.params import WristParams
from softwrist.simulation.controllers import CONTROLLERS
from softwrist.simulation.scenarios import MOTIONS, check_duration

__all__ = [
    "BACKENDS",
    "BOOL_PARAMETERS",
    "C_DESIGNS",
    "DISTRIBUTIONS",
    "MAX_RUNS",
    "PARAMETERS",
    "PLANTS",
    "SAMPLE_METHODS",
    "SHIPPED_SPECS",
    "CampaignSpec",
    "Distribution",
    "MotionSpec",
    "StudySpec",
    "check_plant",
    "load_spec",
    "parse_spec",
]

#: Parameters a campaign may vary (module docstring).
PARAMETERS = ("stiffness_scale", "inertia_scale", "hand", *OVERRIDE_ALIASES)
#: Parameters that take true/false (grid only).
BOOL_PARAMETERS = ("hand", "gravity_on")
#: Distribution kinds and the meaning of their two numbers.
DISTRIBUTIONS = {
    "uniform": "[low, high]",
    "normal": "[mean, std]",
    "lognormal": "[median, sigma of the logarithm]",
}
SAMPLE_METHODS = ("random", "sobol", "lhs", "saltelli")
#: Plant physics by name: the constant-curvature Lagrangian wrist (``cc-c``: the same, its step
#: compiled in C, equal to rounding), or the MuJoCo twin (its default settings).
PLANTS = ("cc", "cc-c", "twin")
#: Controller backends: the registry's Python designs, or their exported C libraries.
BACKENDS = ("python", "c")
#: Designs with a C export (``backend = "c"``).
C_DESIGNS = ("paper", "robust")  #: the designs with a C export (export.registry.EXPORTED)
_SIM_PRESETS = ("paper", "rig", "ideal")
#: Most runs a campaign may have (a bigger spec is refused before anything runs: split it).
MAX_RUNS = 1_000_000
#: Specs shipped in ``softwrist/presets/campaigns``, by name.
SHIPPED_SPECS = ("mismatch", "monte-carlo")

_STUDY_KEYS = {"name", "designs", "motions", "plant", "backend", "preset", "wrist", "duration_s"}
_STUDY_KEYS |= {"camera_seed", "grid", "distributions", "sample", "tac"}
_INHERITED: tuple[str, ...] = ("designs", "motions", "plant", "backend", "preset", "wrist")
_INHERITED += ("duration_s", "camera_seed", "tac")
#: Keys a TAC study does not take (its [tac] table says its plants; its runs are trials).
_NOT_TAC = ("motions", "plant", "backend", "duration_s", "camera_seed")
_TOP_KEYS = _STUDY_KEYS | {"seed", "study", "description"}


@dataclass(frozen=True)
class Distribution:
    """A parameter distribution; ``a, b`` as in :data:`DISTRIBUTIONS`."""

    kind: str
    a: float
    b: float


@dataclass(frozen=True)
class MotionSpec:
    """A motion of a study.

    Attributes
    ----------
    name : str
        Label in the results.
    motion : str
        One of the paper's motions (``MOTIONS``): sets the bending plane.
    circle : bool
        Circumduction (30 deg, 0.5 Hz) instead of the point-to-point move.
    disturbance : bool
        The 2 N, 10 ms tip pulse at t = 2 s.
    gamma_deg : float or None
        Bending-plane azimuth [deg] overriding the motion's.
    duration_s : float or None
        Run length [s] (None: the study's).
    """

    name: str
    motion: str = "ulnar"
    circle: bool = False
    disturbance: bool = False
    gamma_deg: float | None = None
    duration_s: float | None = None


@dataclass(frozen=True)
class StudySpec:
    """One study: its runs are grid x samples x motions x designs (module docstring)."""

    name: str
    designs: tuple[str, ...]
    motions: tuple[MotionSpec, ...]
    plant: str
    preset: str
    wrist: WristParams
    duration_s: float
    camera_seed: int | None
    grid: tuple[tuple[str, tuple[float | bool, ...]], ...]
    distributions: tuple[tuple[str, Distribution], ...]
    method: str
    n: int
    backend: str = "python"
    #: The TAC test the study runs instead of its motions (None: the motions).
    tac: TacSpec | None = None
    #: How error messages name the study's keys ("" or "study[i].").
    prefix: str = dataclasses.field(default="", compare=False)

    @property
    def parameters(self) -> tuple[str, ...]:
        """Names of the parameters this study varies (grid first)."""
        return tuple(k for k, _ in self.grid) + tuple(k for k, _ in self.distributions)

    @property
    def n_grid(self) -> int:
        """Number of grid points."""
        return math.prod(len(v) for _, v in self.grid)

    @property
    def n_samples(self) -> int:
        """Number of sample points (Saltelli: n (d + 2) rows for d distributions)."""
        if not self.distributions:
            return 1
        if self.method == "saltelli":
            return self.n * (len(self.distributions) + 2)
        return self.n

    @property
    def n_cases(self) -> int:
        """Runs of one grid and sample point and design: the motions, or a TAC study's plants
        x trials."""
        return len(self.motions) if self.tac is None else len(self.tac.plants) * self.tac.trials

    @property
    def n_runs(self) -> int:
        """Number of runs of the study (a TAC study's: its trials)."""
        return self.n_grid * self.n_samples * self.n_cases * len(self.designs)


@dataclass(frozen=True)
class CampaignSpec:
    """A parsed campaign: a name, the seed of every random draw, and its studies; ``text`` is
    the spec file's text, ``source`` the shipped spec's name or the file's absolute path."""

    name: str
    seed: int
    studies: tuple[StudySpec, ...]
    text: str = ""
    source: str = ""

    @property
    def n_runs(self) -> int:
        """Number of runs of the campaign."""
        return sum(s.n_runs for s in self.studies)

    @property
    def parameters(self) -> tuple[str, ...]:
        """Every parameter any study varies, in the order they first appear."""
        return tuple(dict.fromkeys(p for s in self.studies for p in s.parameters))


def _number(field: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ConfigError(f"{field} = {v!r} must be a finite number")
    return float(v)


def _parse_motion(field: str, m: Any) -> MotionSpec:
    if isinstance(m, str):
        m = {"motion": m}
    if not isinstance(m, Mapping):
        raise ConfigError(f"{field} = {m!r} must be a motion name or a table")
    allowed = {"name", "motion", "circle", "disturbance", "gamma_deg", "duration_s"}
    for key in m:
        if key not in allowed:
            raise ConfigError(f"unknown key {field}.{key}; allowed: {', '.join(sorted(allowed))}")
    motion = m.get("motion", "ulnar")
    if motion not in MOTIONS:
        raise ConfigError(f"{field}.motion = {motion!r}; allowed: {', '.join(MOTIONS)}")
    flags = {}
    for key in ("circle", "disturbance"):
        if not isinstance(m.get(key, False), bool):
            raise ConfigError(f"{field}.{key} = {m[key]!r} must be true or false")
        flags[key] = bool(m.get(key, False))
    gamma = None if "gamma_deg" not in m else _number(f"{field}.gamma_deg", m["gamma_deg"])
    dur = None if "duration_s" not in m else check_duration(f"{field}.duration_s", m["duration_s"])
    default = motion + ("-circle" if flags["circle"] else "") + ("-pulse" * flags["disturbance"])
    name = m.get("name", default)
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{field}.name = {name!r} must be a non-empty string")
    return MotionSpec(name, motion, flags["circle"], flags["disturbance"], gamma, dur)


def check_plant(name: object) -> None:
    """Raise ConfigError unless the plant physics ``name`` can run here."""
    if name not in PLANTS:
        raise ConfigError(f"plant = {name!r}; allowed: {', '.join(PLANTS)}")
    if name == "cc-c" and shutil.which(os.environ.get("CC") or "cc") is None:
        raise ConfigError("plant = 'cc-c' needs a C compiler (set CC or install gcc)")
    if name == "twin" and importlib.util.find_spec("mujoco") is None:
        raise ConfigError("plant = 'twin' needs MuJoCo, a dependency of softwrist that is not "
                          "installed: pip install mujoco")  # fmt: skip


def _check_backend(field: str, backend: object, designs: tuple[str, ...]) -> str:
    if backend not in BACKENDS:
        raise ConfigError(f"{field}backend = {backend!r}; allowed: {', '.join(BACKENDS)}")
    if backend == "c":
        for d in designs:
            if d not in C_DESIGNS:
                raise ConfigError(f"{field}backend = 'c': design {d!r} has no C export; "
                                  f"designs with one: {', '.join(C_DESIGNS)}")  # fmt: skip
        if shutil.which(os.environ.get("CC") or "cc") is None:
            raise ConfigError(f"{field}backend = 'c' needs a C compiler (set CC or install gcc)")
    return str(backend)


def _check_parameter(field: str, name: str, tac: bool = False) -> None:
    allowed = PARAMETERS + USER_PARAMETERS if tac else PARAMETERS
    if name not in allowed:
        more = "; a [tac] study also takes user_FIELD" if not tac else ""
        raise ConfigError(
            f"{field}: unknown parameter {name!r}; allowed: {', '.join(allowed)}{more}"
        )


def _parse_grid(
    field: str, grid: Any, tac: bool = False
) -> tuple[tuple[str, tuple[float | bool, ...]], ...]:
    if not isinstance(grid, Mapping):
        raise ConfigError(f"{field} must be a table of NAME = [values]")
    out = []
    for name, values in grid.items():
        _check_parameter(f"{field}.{name}", name, tac)
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{field}.{name} = {values!r} must be a non-empty list")
        if name in BOOL_PARAMETERS:
            if not all(isinstance(v, bool) for v in values):
                raise ConfigError(f"{field}.{name} = {values!r} must be a list of true/false")
            vals: tuple[float | bool, ...] = tuple(values)
        else:
            vals = tuple(_number(f"{field}.{name}", v) for v in values)
        if len(set(vals)) != len(vals):
            raise ConfigError(f"{field}.{name} = {values!r} repeats a value")
        out.append((str(name), vals))
    return tuple(out)


def _parse_distribution(field: str, d: Any) -> Distribution:
    if not isinstance(d, Mapping) or len(d) != 1:
        raise ConfigError(f"{field} must be one of {{ uniform = [low, high] }}, "
                          "{ normal = [mean, std] }, { lognormal = [median, sigma] }")  # fmt: skip
    ((kind, ab),) = d.items()
    if kind not in DISTRIBUTIONS:
        raise ConfigError(f"{field}: unknown distribution {kind!r}; allowed: "
                          f"{', '.join(DISTRIBUTIONS)}")  # fmt: skip
    if not isinstance(ab, list) or len(ab) != 2:
        raise ConfigError(f"{field}.{kind} = {ab!r} must be {DISTRIBUTIONS[kind]}")
    a, b = (_number(f"{field}.{kind}", v) for v in ab)
    if kind == "uniform" and not a < b:
        raise ConfigError(f"{field}.uniform = {ab!r}: low must be below high")
    if kind in ("normal", "lognormal") and not b > 0:
        raise ConfigError(f"{field}.{kind} = {ab!r}: the spread must be > 0")
    if kind == "lognormal" and not a > 0:
        raise ConfigError(f"{field}.lognormal = {ab!r}: the median must be > 0")
    return Distribution(str(kind), a, b)


def _parse_sample(field: str, sample: Any, has_dists: bool) -> tuple[str, int]:
    if not isinstance(sample, Mapping):
        raise ConfigError(f"{field} must be a table with method and n")
    for key in sample:
        if key not in ("method", "n"):
            raise ConfigError(f"unknown key {field}.{key}; allowed: method, n")
    method = sample.get("method", "random")
    if method not in SAMPLE_METHODS:
        raise ConfigError(f"{field}.method = {method!r}; allowed: {', '.join(SAMPLE_METHODS)}")
    n = sample.get("n", 1 if not has_dists else None)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ConfigError(f"{field}.n = {n!r} must be a positive integer")
    if has_dists is False and sample:
        raise ConfigError(f"{field} needs a [distributions] table to sample from")
    return str(method), n


def _parse_designs(field: str, designs: Any) -> tuple[str, ...]:
    if designs == "all":
        return tuple(CONTROLLERS)
    return name_list(field, designs, tuple(CONTROLLERS), "design", " or 'all'")


def _parse_wrist(field: str, wrist: Any, base: Path) -> WristParams:
    if not isinstance(wrist, str):
        raise ConfigError(f"{field} = {wrist!r} must be a preset name or a TOML path")
    return load_wrist(wrist if wrist in PRESETS else base / wrist)


def _parse_study(field: str, doc: Mapping[str, Any], base: Path) -> StudySpec:
    for key in doc:
        if key not in _STUDY_KEYS:
            raise ConfigError(
                f"unknown key {field}{key}; allowed: {', '.join(sorted(_STUDY_KEYS))}"
            )
    tac = None if "tac" not in doc else parse_tac(f"{field}tac", doc["tac"])
    if tac is not None:
        for key in _NOT_TAC:
            if key in doc:
                raise ConfigError(f"{field}{key}: a [tac] study takes no {key} (its runs are "
                                  "TAC trials on [tac] plants, Python designs)")  # fmt: skip
        for p in tac.plants:
            try:
                check_plant(p)
            except ConfigError as exc:
                raise ConfigError(f"{field}tac.plants: {exc}") from None
    plant = doc.get("plant", "cc")
    try:
        check_plant(plant)
    except ConfigError as exc:
        raise ConfigError(f"{field}{exc}") from None
    preset = doc.get("preset", "rig")
    if tac is not None and preset != "rig":
        raise ConfigError(f"{field}preset = {preset!r}: a [tac] study runs on the rig preset")
    if preset not in _SIM_PRESETS:
        raise ConfigError(f"{field}preset = {preset!r}; allowed: {', '.join(_SIM_PRESETS)}")
    duration = check_duration(f"{field}duration_s", doc.get("duration_s", 10.0))
    cam = doc.get("camera_seed", "per-run")
    if cam != "per-run" and (isinstance(cam, bool) or not isinstance(cam, int) or cam < 0):
        raise ConfigError(f"{field}camera_seed = {cam!r} must be 'per-run' or an integer >= 0")
    motions = doc.get("motions", ["ulnar"])
    if not isinstance(motions, list) or not motions:
        raise ConfigError(f"{field}motions must be a non-empty list")
    ms = tuple(_parse_motion(f"{field}motions[{i}]", m) for i, m in enumerate(motions))
    if len({m.name for m in ms}) != len(ms):
        raise ConfigError(f"{field}motions: two motions share a name")
    grid = _parse_grid(f"{field}grid", doc.get("grid", {}), tac is not None)
    dists_doc = doc.get("distributions", {})
    if not isinstance(dists_doc, Mapping):
        raise ConfigError(f"{field}distributions must be a table of NAME = {{ kind = [a, b] }}")
    dists = []
    for name, d in dists_doc.items():
        _check_parameter(f"{field}distributions.{name}", name, tac is not None)
        if name in BOOL_PARAMETERS or any(name == g for g, _ in grid):
            raise ConfigError(f"{field}distributions.{name}: a true/false or grid parameter")
        dists.append((str(name), _parse_distribution(f"{field}distributions.{name}", d)))
    method, n = _parse_sample(f"{field}sample", doc.get("sample", {}), bool(dists))
    name = doc.get("name", "main")
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{field}name = {name!r} must be a non-empty string")
    designs = _parse_designs(f"{field}designs", doc.get("designs", ["robust"]))
    backend = _check_backend(field, doc.get("backend", "python"), designs)
    return StudySpec(
        name, designs, ms, plant,
        preset, _parse_wrist(f"{field}wrist", doc.get("wrist", "default"), base), duration,
        None if cam == "per-run" else int(cam), grid, tuple(dists), method, n, backend, tac,
        field,
    )  # fmt: skip


def parse_spec(
    doc: Mapping[str, Any], base: Path = Path("."), text: str = "", source: str = ""
) -> CampaignSpec:
    """A :class:`CampaignSpec` from a parsed TOML document; relative wrist paths from ``base``."""
    for key in doc:
        if key not in _TOP_KEYS:
            raise ConfigError(f"unknown key {key}; allowed: {', '.join(sorted(_TOP_KEYS))}")
    seed = doc.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"seed = {seed!r} must be an integer >= 0")
    name = doc.get("name", "campaign")
    if not isinstance(name, str):
        raise ConfigError(f"name = {name!r} must be a string")
    studies_doc = doc.get("study")
    studies: tuple[StudySpec, ...]
    if studies_doc is None:
        studies = (_parse_study("", {k: v for k, v in doc.items() if k in _STUDY_KEYS}, base),)
    else:
        if not isinstance(studies_doc, list) or not studies_doc:
            raise ConfigError("study must be a non-empty array of tables ([[study]])")
        shared = {k: doc[k] for k in _INHERITED if k in doc}
        for k in ("grid", "distributions", "sample"):
            if k in doc:
                raise ConfigError(f"{k}: with [[study]] tables, put [{k}] inside each study")
        studies = tuple(
            _parse_study(f"study[{i}].", {**shared, "name": f"study{i}", **s}, base)
            if isinstance(s, Mapping)
            else _parse_study(f"study[{i}].", {"bad": s}, base)
            for i, s in enumerate(studies_doc)
        )
    if len({s.name for s in studies}) != len(studies):
        raise ConfigError("study: two studies share a name")
    spec = CampaignSpec(name, int(seed), studies, text, source)
    if spec.n_runs > MAX_RUNS:
        counts = ", ".join(f"study {s.name}: {s.n_runs:,}" for s in studies)
        raise ConfigError(
            f"the spec has {spec.n_runs:,} runs ({counts}); at most {MAX_RUNS:,} a campaign: "
            "split it or lower its grid, n, motions, [tac] trials or designs"
        )
    return spec


def load_spec(path: str | Path) -> CampaignSpec:
    """Read and validate a campaign spec file (or a name of :data:`SHIPPED_SPECS`); errors name
    the file and the field."""
    p = Path(path)
    source = str(p.resolve())
    if str(path) in SHIPPED_SPECS and not p.exists():
        p = Path(str(resources.files("softwrist") / "presets" / "campaigns" / f"{path}.toml"))
        source = str(path)
    doc = read_toml(p)
    try:
        return parse_spec(doc, p.parent, p.read_text(), source)
    except ConfigError as exc:
        msg = str(exc)
        raise ConfigError(msg if msg.startswith(str(p)) else f"{p}: {msg}") from None
