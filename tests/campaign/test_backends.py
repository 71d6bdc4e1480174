"""The campaign's plants and controller backends: the compiled plant and the C controller give
the Python path's rows; the twin runs."""

from __future__ import annotations

import math
import shutil

import pytest

from softwrist.campaign.runs import execute_run
from softwrist.campaign.sampling import iter_runs
from softwrist.campaign.spec import parse_spec

needs_cc = pytest.mark.skipif(
    shutil.which("cc") is None and shutil.which("gcc") is None, reason="no C compiler"
)

SPEC = {
    "seed": 3, "preset": "rig", "duration_s": 2.5, "designs": ["robust"],
    "motions": ["ulnar", {"motion": "flexion", "disturbance": True}],
    "grid": {"stiffness_scale": [0.7, 1.3]},
}  # fmt: skip
COMPARED = ("rmse_rad", "steady_state_error_rad", "peak_error_rad", "settling_time_s", "diverged")


def _rows(**changes: object) -> list[dict]:
    spec = parse_spec(SPEC | changes)
    return [execute_run(run) for run in iter_runs(spec)]


def _same(a: dict, b: dict, tol: float) -> None:
    assert a["status"] == b["status"] == "ok", (a["error"], b["error"])
    for key in COMPARED:
        x, y = a[key], b[key]
        if isinstance(x, float) and isinstance(y, float):
            assert math.isclose(x, y, rel_tol=0, abs_tol=tol), key
        else:
            assert x == y, key


@needs_cc
def test_compiled_plant_rows_equal_the_python_rows() -> None:
    ref, fast = _rows(), _rows(plant="cc-c")
    assert len(ref) == len(fast) == 4
    for a, b in zip(ref, fast, strict=True):
        assert (a["index"], b["plant"], b["backend"]) == (b["index"], "cc-c", "python")
        _same(a, b, 1e-9)
    assert len({r["rmse_rad"] for r in ref}) == 4  # four different runs


@needs_cc
@pytest.mark.parametrize("design", ["paper", "robust"])
def test_c_controller_rows_equal_the_python_design(design: str) -> None:
    ref = _rows(designs=[design], motions=["ulnar"])
    fast = _rows(designs=[design], motions=["ulnar"], plant="cc-c", backend="c")
    for a, b in zip(ref, fast, strict=True):
        assert b["backend"] == "c" and a["run_id"] != b["run_id"]
        _same(a, b, 1e-9)


def test_the_twin_is_a_plant_of_its_own() -> None:
    pytest.importorskip("mujoco")
    ref = _rows(motions=["ulnar"], duration_s=1.5)
    twin = _rows(motions=["ulnar"], duration_s=1.5, plant="twin")
    for a, b in zip(ref, twin, strict=True):
        assert b["status"] == "ok", b["error"]
        assert b["plant"] == "twin"
        assert b["rmse_rad"] != a["rmse_rad"]  # another physics
        assert b["rmse_rad"] < 0.2
