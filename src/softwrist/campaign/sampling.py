"""The runs of a campaign, enumerated lazily in a fixed order, each with a stable id.

Sample points are unit points u in [0, 1)^d mapped through each distribution's quantile
function (inverse CDF):

* ``random``: u of sample j drawn from ``numpy.random.default_rng([seed, study, j])``;
* ``sobol``: the scrambled Sobol sequence (``scipy.stats.qmc.Sobol``, seeded), point j read
  with ``fast_forward`` in chunks of :data:`CHUNK` points;
* ``lhs``: a Latin hypercube of all n points (n x d floats, made once per study);
* ``saltelli``: Saltelli's design for Sobol indices from a 2d-dimensional Sobol sequence; base
  point k gives the d + 2 rows A_k, AB_k^1 .. AB_k^d, B_k (SALib's order without second-order
  terms), where AB^i is A with column i taken from B.

Nothing depends on the number of workers or the order runs finish in: a run's sample point
comes from the spec's seed and its sample index, its camera seed (unless the study fixes one)
from the seed and the run's content, so extending a grid changes no other run. Runs are yielded
one at a time, so a 100,000-run campaign never holds more than one chunk of sample points.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import warnings
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import stats
from scipy.stats import qmc

from softwrist.campaign.spec import CampaignSpec, Distribution, MotionSpec, StudySpec
from softwrist.campaign.tac_spec import TacTrial

__all__ = ["CHUNK", "Run", "iter_runs", "quantile", "unit_points"]

#: Sample points computed at a time.
CHUNK = 1024

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Run:
    """One run of a campaign: everything a worker needs, and its identity.

    Attributes
    ----------
    run_id : str
        16 hex digits of the SHA-256 of the run's study, design, motion, parameters, camera
        seed and sample index: the same run has the same id in any campaign, on any cluster.
    index : int
        Position in the campaign's order.
    study : StudySpec
        The study it belongs to (plant, preset, wrist, duration).
    design : str
        Controller design.
    motion : MotionSpec
        The motion.
    params : tuple of (str, float or bool)
        Parameter values (grid first).
    sample : int
        Sample index j (0 without distributions).
    camera_seed : int
        Seed of the camera noise and dropped frames (a TAC trial's: the trial's seed).
    tac : TacTrial or None
        A TAC study's run: its plant and trial (None: a motion's run).
    """

    run_id: str
    index: int
    study: StudySpec
    design: str
    motion: MotionSpec
    params: tuple[tuple[str, float | bool], ...]
    sample: int
    camera_seed: int
    tac: TacTrial | None = None


def quantile(d: Distribution, u: FloatArray) -> FloatArray:
    """The values of ``d`` at cumulative probabilities ``u`` (any shape, in (0, 1))."""
    if d.kind == "uniform":
        return d.a + u * (d.b - d.a)
    z = stats.norm.ppf(np.clip(u, 1e-12, 1.0 - 1e-12))
    if d.kind == "normal":
        return np.asarray(d.a + d.b * z, dtype=float)
    return np.asarray(d.a * np.exp(d.b * z), dtype=float)


def _sobol(dim: int, seed: int, start: int, stop: int) -> FloatArray:
    s = qmc.Sobol(dim, scramble=True, seed=np.random.default_rng(seed))
    if start:
        s.fast_forward(start)
    with warnings.catch_warnings():  # chunks are not powers of 2; the sequence is the same
        warnings.simplefilter("ignore", UserWarning)
        return np.asarray(s.random(stop - start), dtype=float)


def unit_points(study: StudySpec, seed: int, study_index: int, start: int, stop: int) -> FloatArray:
    """Unit sample points ``start .. stop - 1`` of a study, shape (stop - start, d)."""
    d = len(study.distributions)
    if d == 0:
        return np.zeros((stop - start, 0))
    key = seed * 1000 + study_index
    if study.method == "random":
        return np.array([np.random.default_rng([seed, study_index, j]).random(d)
                         for j in range(start, stop)]).reshape(-1, d)  # fmt: skip
    if study.method == "sobol":
        return _sobol(d, key, start, stop)
    if study.method == "lhs":
        lhs = qmc.LatinHypercube(d, seed=np.random.default_rng(key)).random(study.n)
        return np.asarray(lhs[start:stop], dtype=float)
    rows = d + 2
    k0, k1 = start // rows, (stop - 1) // rows + 1
    base = _sobol(2 * d, key, k0, k1)
    out = np.empty((stop - start, d))
    for i, j in enumerate(range(start, stop)):
        a, b = base[j // rows - k0, :d], base[j // rows - k0, d:]
        r = j % rows
        out[i] = a if r == 0 else b if r == rows - 1 else np.where(np.arange(d) == r - 1, b, a)
    return out


def _study_key(study: StudySpec) -> str:
    """What of a study enters its runs' ids: name, plant, preset, duration, wrist, the
    controller backend when it is not the Python one, and a TAC study's [tac] table."""
    doc = [study.name, study.plant, study.preset, repr(study.duration_s), repr(study.wrist)]
    if study.backend != "python":
        doc.append(study.backend)
    if study.tac is not None:
        doc.append(repr(study.tac))
    return hashlib.sha256(json.dumps(doc).encode()).hexdigest()


def _run_id(study_key: str, design: str, motion: MotionSpec, params: dict, sample: int,
            camera_seed: int, tac: TacTrial | None = None) -> str:  # fmt: skip
    doc: dict = {
        "study": study_key, "design": design, "motion": repr(motion),
        "params": {k: repr(v) for k, v in params.items()}, "sample": sample,
        "camera_seed": camera_seed,
    }  # fmt: skip
    if tac is not None:
        doc["tac"] = repr(tac)
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:16]


def _camera_seed(study: StudySpec, seed: int, motion: MotionSpec, params: dict,
                 sample: int) -> int:  # fmt: skip
    """The study's fixed seed, or one drawn from the spec seed and the run's content (all
    designs of a plant and motion see the same camera noise)."""
    if study.camera_seed is not None:
        return study.camera_seed
    doc = [seed, study.name, repr(motion), {k: repr(v) for k, v in params.items()}, sample]
    return int(hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:8], 16)


def _cases(spec: CampaignSpec, study: StudySpec) -> list[tuple[MotionSpec, TacTrial | None]]:
    """The motions of a study, or a TAC study's (plant, trial) pairs under the motion
    ``tac`` (its targets from the spec's seed, the same in every cell)."""
    if study.tac is None:
        return [(m, None) for m in study.motions]
    trials = study.tac.trial_set(spec.seed)
    motion = MotionSpec("tac")
    return [(motion, TacTrial(p, k, t)) for p in study.tac.plants for k, t in enumerate(trials)]


def _study_runs(spec: CampaignSpec, s: int, first: int) -> Iterator[Run]:
    study = spec.studies[s]
    cases = _cases(spec, study)
    grid_names = [k for k, _ in study.grid]
    grid_points = list(itertools.product(*(v for _, v in study.grid)))
    key = _study_key(study)
    index = first
    for point in grid_points:
        for start in range(0, study.n_samples, CHUNK):
            stop = min(start + CHUNK, study.n_samples)
            units = unit_points(study, spec.seed, s, start, stop)
            values = [quantile(d, units[:, c]) for c, (_, d) in enumerate(study.distributions)]
            for j in range(start, stop):
                params: dict[str, float | bool] = dict(zip(grid_names, point, strict=True))
                for c, (name, _) in enumerate(study.distributions):
                    params[name] = float(values[c][j - start])
                for motion, tac in cases:
                    cam = _camera_seed(study, spec.seed, motion, params, j)
                    cam = cam if tac is None else tac.trial.seed
                    for design in study.designs:
                        rid = _run_id(key, design, motion, params, j, cam, tac)
                        yield Run(rid, index, study, design, motion, tuple(params.items()), j,
                                  cam, tac)  # fmt: skip
                        index += 1


def iter_runs(spec: CampaignSpec) -> Iterator[Run]:
    """Every run of the campaign in its fixed order (studies, grid, samples, motions, designs)."""
    first = 0
    for s, study in enumerate(spec.studies):
        yield from _study_runs(spec, s, first)
        first += study.n_runs
