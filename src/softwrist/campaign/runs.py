"""One campaign run on a worker: its wrists, its :class:`~softwrist.simulation.study.Case`,
and the row of results it returns.

The row has every parameter (``param_NAME``), every metric of
:class:`~softwrist.simulation.metrics.Metrics`, the circle's tip-direction RMSE and the peak
error after the pulse where they apply, the status (``ok``, or ``error`` with the one-line
message of the error the run raised), the diverged flag, the wall and CPU time and the
versions; a TAC study's row (:func:`tac_row`) has its trial's measures instead of the metrics.
Only ``wall_time_s``, ``cpu_time_s`` and the QP solve times are measured clocks;
every other value is a function of the spec alone.
"""

from __future__ import annotations

import functools
import math
import platform
import time
import warnings
from collections.abc import Iterable
from dataclasses import replace
from importlib import metadata
from typing import Any

import numpy as np
import scipy

from softwrist.campaign.sampling import Run
from softwrist.campaign.spec import C_DESIGNS, StudySpec, check_plant
from softwrist.campaign.tac_spec import split_user, user_settings
from softwrist.control.inverse_dynamics import IDMPCSettings
from softwrist.errors import ConfigError
from softwrist.io.config import apply_overrides
from softwrist.model.params import WristParams, check_range
from softwrist.simulation.metrics import Metrics
from softwrist.simulation.mjcf import TwinSettings
from softwrist.simulation.results import SimResult
from softwrist.simulation.scenarios import paper_scenario
from softwrist.simulation.study import (
    Case,
    ControllerFactory,
    circle_direction_rmse,
    run_case,
    with_payload,
)
from softwrist.simulation.user.tac import TacTask, run_tac_trial
from softwrist.simulation.user.user import UserSettings

__all__ = [
    "METRIC_COLUMNS",
    "SCALE_PARAMETERS",
    "build_case",
    "controller_factory",
    "execute_run",
    "execute_runs",
    "run_wrists",
    "scale_inertia",
    "simulate",
    "tac_row",
    "tac_wrists",
    "versions",
]

#: Metric columns of a row, beyond the fields of Metrics.
EXTRA_METRICS = ("tip_direction_rmse_deg", "peak_error_after_disturbance_rad")
METRIC_COLUMNS = (*Metrics.__dataclass_fields__, *EXTRA_METRICS)
#: Parameters that multiply the model's values (factors, > 0).
SCALE_PARAMETERS = ("inertia_scale", "stiffness_scale")


def scale_inertia(p: WristParams, f: float) -> WristParams:
    """``p`` with every moving mass and inertia (discs, backbone, tendons, hand) times ``f``."""
    out = replace(p, disc_mass=p.disc_mass * f, backbone_mass=p.backbone_mass * f,
                  disc_inertia_x=p.disc_inertia_x * f, disc_inertia_z=p.disc_inertia_z * f,
                  tendons=replace(p.tendons, mass=p.tendons.mass * f))  # fmt: skip
    if p.payload is not None:
        h = p.payload
        out = replace(out, payload=replace(h, mass=h.mass * f, inertia_x=h.inertia_x * f,
                                           inertia_z=h.inertia_z * f))  # fmt: skip
    return out


def run_wrists(
    wrist: WristParams, values: Iterable[tuple[str, float | bool]]
) -> tuple[WristParams, WristParams]:
    """The controller's model and the plant of a run with parameter ``values``.

    The model is ``wrist`` (with the hand if ``hand``); the plant is that model scaled
    (``inertia_scale``, ``stiffness_scale``: factors > 0) and then given the absolute values of
    the other parameters (:func:`~softwrist.io.config.apply_overrides`, the rules of
    ``--plant-set``). Every field is checked by :class:`~softwrist.model.params.WristParams`.

    Raises
    ------
    ConfigError
        A factor <= 0, or a value that makes a field of the plant leave its range.
    """
    params = dict(values)
    model = with_payload(wrist, bool(params.pop("hand", False)))
    plant = model
    for name in SCALE_PARAMETERS:
        if name in params:
            check_range(name, float(params[name]), 0.0, math.inf, low_open=True, high_open=True)
    if "inertia_scale" in params:
        plant = scale_inertia(plant, float(params.pop("inertia_scale")))
    if "stiffness_scale" in params:
        plant = replace(plant, stiffness=model.stiffness * float(params.pop("stiffness_scale")))
    return model, apply_overrides(plant, {k: repr(v) for k, v in params.items()})


def tac_wrists(
    study: StudySpec, values: Iterable[tuple[str, Any]]
) -> tuple[WristParams, WristParams, UserSettings]:
    """A TAC run's model, plant (:func:`run_wrists` with the hand on unless the grid takes it
    off) and user (:func:`~softwrist.campaign.tac_spec.user_settings`) from its ``values``."""
    assert study.tac is not None
    wrist, user = split_user(values)
    model, plant = run_wrists(study.wrist, [("hand", True), *wrist])
    return model, plant, user_settings(study.tac.user, user)


def tac_row(run: Run) -> dict[str, Any]:
    """The measures of a TAC run's trial (:data:`~softwrist.campaign.tac_spec.TAC_COLUMNS`
    and ``diverged``; the completion time and path efficiency None when not completed)."""
    assert run.tac is not None
    model, plant, user = tac_wrists(run.study, run.params)
    twin = TwinSettings() if run.tac.plant == "twin" else None
    task = TacTask(run.design, run.tac.index, run.tac.trial, plant, user, twin, model=model)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a ringing design's observer warns of a mismatch
        o = run_tac_trial(task)
    return {"tac_completed": o.completed, "tac_time_s": _finite_or_none(o.time),
            "tac_path_efficiency": _finite_or_none(o.path_efficiency),
            "tac_overshoot_pct": _finite_or_none(o.overshoot), "diverged": o.diverged}  # fmt: skip


def build_case(run: Run) -> Case:
    """The simulation case of a run: its model and plant from :func:`run_wrists`."""
    model, plant = run_wrists(run.study.wrist, run.params)
    m = run.motion
    scenario = paper_scenario(m.motion)
    gamma = None if m.gamma_deg is None else math.radians(m.gamma_deg)
    return Case(
        f"{run.design} {m.name}", m.motion, plant, model, IDMPCSettings(), scenario.reference,
        m.duration_s or run.study.duration_s, m.disturbance, run.study.preset, run.design, gamma,
        m.circle, run.camera_seed,
    )  # fmt: skip


def simulate(case: Case, plant: str, backend: str = "python") -> tuple[SimResult, Metrics]:
    """Run ``case`` on the plant physics ``plant`` with the controller ``backend``: the one
    place a new physics or backend is added (here and in
    :func:`~softwrist.campaign.spec.check_plant`)."""
    check_plant(plant)
    make = controller_factory(case.design or "robust") if backend == "c" else None
    if plant == "twin":
        return run_case(replace(case, twin=TwinSettings()), make=make)
    if plant == "cc-c":
        from softwrist.export.compiled_plant import CompiledCCPlant

        return run_case(case, make=make, plant=CompiledCCPlant)
    return run_case(case, make=make)


def controller_factory(design: str) -> ControllerFactory:
    """The exported C library of ``design`` as a rig-loop controller factory (model, gamma,
    rig): :func:`softwrist.export.registry.c_factory`, whose library is generated and compiled
    (cached) once per worker process, controller model and rig, a fresh controller on it for
    every run (one library for every camera seed: the runs of a ``per-run`` seed share it)."""
    if design not in C_DESIGNS:
        raise ConfigError(f"design {design!r} has no C export; with one: {', '.join(C_DESIGNS)}")
    from softwrist.export.registry import c_factory

    return c_factory(design)


@functools.cache
def versions() -> str:
    """The versions a row was computed with (read once per process)."""
    try:
        own = metadata.version("softwrist")
    except metadata.PackageNotFoundError:
        own = "unknown"
    return (f"softwrist {own}, numpy {np.__version__}, scipy {scipy.__version__}, "
            f"python {platform.python_version()}")  # fmt: skip


def _extras(result: SimResult, case: Case) -> dict[str, float | None]:
    peak = None
    if result.disturbance_start is not None:
        after = result.t >= result.disturbance_start
        peak = float(np.max(np.abs(result.error[after]))) if after.any() else None
    return {"tip_direction_rmse_deg": circle_direction_rmse(result, case),
            "peak_error_after_disturbance_rad": peak}  # fmt: skip


def _finite_or_none(v: Any) -> Any:
    return None if isinstance(v, float) and not math.isfinite(v) else v


def execute_run(run: Run) -> dict[str, Any]:
    """Simulate a run and return its row; an error of the run becomes ``status = "error"``."""
    t0, c0 = time.perf_counter(), time.process_time()
    row: dict[str, Any] = {
        "run_id": run.run_id, "index": run.index, "study": run.study.name,
        "design": run.design, "motion": run.motion.name, "plant": run.study.plant,
        "backend": run.study.backend, "preset": run.study.preset, "sample": run.sample,
        "camera_seed": run.camera_seed,
    }  # fmt: skip
    row |= {f"param_{k}": v for k, v in run.params}
    row |= dict.fromkeys(METRIC_COLUMNS)
    if run.tac is not None:
        row |= {"plant": run.tac.plant, "trial": run.tac.index,
                "tac_target_ux_rad": run.tac.trial.target[0],
                "tac_target_uy_rad": run.tac.trial.target[1]}  # fmt: skip
    try:
        if run.tac is not None:
            row |= tac_row(run)
        else:
            case = build_case(run)
            result, metrics = simulate(case, run.study.plant, run.study.backend)
            row |= {k: _finite_or_none(v) for k, v in metrics.__dict__.items()}
            row |= _extras(result, case)
        row["status"], row["error"] = "ok", ""
    except Exception as exc:  # a run's own failure is a result, not the campaign's end
        row["status"], row["error"] = "error", f"{type(exc).__name__}: {exc}".splitlines()[0]
    tac = run.study.tac
    row["duration_s"] = tac.timeout if tac else run.motion.duration_s or run.study.duration_s
    row["wall_time_s"] = time.perf_counter() - t0
    row["cpu_time_s"] = time.process_time() - c0
    row["versions"] = versions()
    return row


def execute_runs(runs: list[Run]) -> list[dict[str, Any]]:
    """The rows of ``runs``, simulated one after the other (a campaign task of several runs:
    each row is the one :func:`execute_run` returns alone)."""
    return [execute_run(run) for run in runs]
