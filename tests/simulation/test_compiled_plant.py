"""The compiled constant-curvature plant against the Python reference CCPlant."""

from __future__ import annotations

import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from softwrist.control.paths import LinePath
from softwrist.export.compiled_plant import CompiledCCPlant, plant_source
from softwrist.model.params import PayloadParams, WristParams
from softwrist.simulation.controllers import make_controller
from softwrist.simulation.plant import CCPlant, Drive
from softwrist.simulation.rig import StepperBank, ideal_preset, rig_preset
from softwrist.simulation.rig_loop import MultiStepPlant, simulate_rig
from softwrist.simulation.scenarios import Disturbance, paper_scenario

pytestmark = pytest.mark.skipif(
    shutil.which("cc") is None and shutil.which("gcc") is None, reason="no C compiler"
)

NOMINAL = WristParams()
HAND = WristParams(payload=PayloadParams())


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("plant-cache")


def _drives(rng: np.random.Generator, n: int) -> list[Drive]:
    out = []
    for i in range(n):
        if i % 2:
            out.append(Drive(travel=tuple(rng.uniform(-2e-3, 8e-3, 4)), k_t=2000.0))
        else:
            out.append(Drive(tensions=tuple(rng.uniform(0.0, 6.0, 4))))
    return out


@pytest.mark.parametrize("params", [NOMINAL, HAND, replace(NOMINAL, damping_ratio=0.2)])
def test_step_equals_reference(params: WristParams, cache: Path) -> None:
    ref, fast = CCPlant(params), CompiledCCPlant(params, cache)
    assert isinstance(fast, MultiStepPlant)
    worst = 0.0
    for i, d in enumerate(_drives(np.random.default_rng(3), 1500)):
        ref.step(i * 5e-4, 5e-4, d)
        fast.step(i * 5e-4, 5e-4, d)
        worst = max(worst, float(np.max(np.abs(ref.state() - fast.state()))))
        assert fast.tensions(d) == pytest.approx(ref.tensions(d), abs=1e-9)
    assert np.max(np.abs(ref.state()[:2])) > 0.05  # the drives moved the wrist
    assert worst <= 1e-12


def test_a_different_wrist_is_a_different_plant(cache: Path) -> None:
    """The comparison can fail: another stiffness gives another trajectory."""
    ref, other = CCPlant(NOMINAL), CompiledCCPlant(replace(NOMINAL, stiffness=0.55), cache)
    d = Drive(tensions=(3.0, 0.0, 0.0, 0.0))
    for i in range(400):
        ref.step(i * 5e-4, 5e-4, d)
        other.step(i * 5e-4, 5e-4, d)
    assert np.max(np.abs(ref.state() - other.state())) > 1e-3


def test_advance_with_motors_equals_the_python_steps(cache: Path) -> None:
    rig = rig_preset()
    ref, fast = CCPlant(HAND), CompiledCCPlant(HAND, cache)
    bank_ref, bank_fast = (StepperBank(rig.actuation, 4) for _ in range(2))
    rng = np.random.default_rng(5)
    k = 0
    for _ in range(60):
        target = rng.uniform(0.0, 6e-3, 4)
        bank_ref.command(target)
        bank_fast.command(target)
        for j in range(k, k + 7):
            bank_ref.advance(5e-4)
            ref.step(j * 5e-4, 5e-4, bank_ref.drive)
        assert fast.step_many(k, 7, 5e-4, bank_fast.drive, bank_fast) == (7, False)
        k += 7
        np.testing.assert_array_equal(bank_fast.position, bank_ref.position)
        assert bank_fast.travel == bank_ref.travel
        assert np.max(np.abs(fast.state() - ref.state())) <= 1e-12
    assert max(bank_ref.travel) > 1e-3


def test_advance_stops_at_divergence(cache: Path) -> None:
    fast = CompiledCCPlant(NOMINAL, cache)
    done, diverged = fast.step_many(0, 100_000, 5e-4, Drive(tensions=(40.0, 0.0, 0.0, 0.0)))
    assert diverged and done < 100_000
    a = float(np.hypot(*fast.state()[:2]))
    assert a > np.pi / 2
    ref = CCPlant(NOMINAL)
    for i in range(done):
        ref.step(i * 5e-4, 5e-4, Drive(tensions=(40.0, 0.0, 0.0, 0.0)))
    assert np.hypot(*ref.state()[:2]) == pytest.approx(a, abs=1e-9)


def test_beyond_the_series_the_reference_steps(cache: Path) -> None:
    """Stages at |a| >= 2 rad leave the compiled series: those steps run in the reference."""
    ref, fast = CCPlant(NOMINAL), CompiledCCPlant(NOMINAL, cache)
    x0 = np.array([1.99, 0.0, 100.0, 1.0])
    ref.x = x0.copy()
    fast.reset()
    fast._x[:] = list(x0)  # a state the protocol cannot set
    d = Drive(tensions=(0.0, 0.0, 0.0, 0.0))
    beyond = 0
    for i in range(4):
        ref.step(i * 1e-4, 1e-4, d)
        fast.step(i * 1e-4, 1e-4, d)
        beyond += np.hypot(*ref.state()[:2]) > 2.0
    assert beyond >= 2
    assert np.max(np.abs(fast.state() - ref.state())) <= 1e-12


def test_gravity_runs_in_the_reference(cache: Path) -> None:
    params = replace(HAND, gravity_on=True)
    ref, fast = CCPlant(params), CompiledCCPlant(params, cache)
    d = Drive(tensions=(2.0, 0.5, 0.0, 0.5))
    for i in range(200):
        ref.step(i * 5e-4, 5e-4, d)
    assert fast.step_many(0, 200, 5e-4, d) == (200, False)
    np.testing.assert_array_equal(fast.state(), ref.state())


def test_one_cached_build_serves_every_wrist(tmp_path: Path) -> None:
    """The wrist is the C's data: a second wrist (or process) compiles nothing."""
    CompiledCCPlant(NOMINAL, tmp_path)
    builds = sorted(p.name for p in tmp_path.glob("build-*"))  # beside it: its lock file
    assert len(builds) == 1
    so = next(tmp_path.glob("build-*/*.so"))
    mtime = so.stat().st_mtime_ns
    CompiledCCPlant(replace(HAND, stiffness=0.7), tmp_path / "..")  # another cache: built
    CompiledCCPlant(replace(HAND, stiffness=0.7), tmp_path)
    assert sorted(p.name for p in tmp_path.glob("build-*")) == builds
    assert so.stat().st_mtime_ns == mtime
    cm = CCPlant(NOMINAL).fast.coefficients[0]
    assert repr(float(cm[0])) not in plant_source()  # no wrist's number in the code


@pytest.mark.parametrize(
    ("preset", "design", "pulse"),
    [("rig", "robust", False), ("rig", "paper", False), ("ideal", "robust", False),
     ("rig", "robust", True)],
)  # fmt: skip
def test_rig_loop_equals_reference(preset: str, design: str, pulse: bool, cache: Path) -> None:
    """The whole closed loop (camera, steppers, controller) on either plant: one trajectory."""
    model = HAND if pulse else NOMINAL
    plant = replace(model, stiffness=model.stiffness * 0.8)
    rig = rig_preset(2) if preset == "rig" else ideal_preset()
    path = LinePath(paper_scenario("ulnar").reference)
    dist = Disturbance() if pulse else None
    runs = [
        simulate_rig(p, make_controller(design, model, 0.0, rig), path, rig, 3.0, dist)
        for p in (plant, CompiledCCPlant(plant, cache))
    ]
    a, b = runs
    assert a.t.size == b.t.size == 3001
    assert float(np.max(a.alpha)) > 0.02  # the wrist moved
    for name in ("ux", "uy", "alpha_meas", "alpha_est", "v", "tensions"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=0, atol=1e-9)


def test_a_diverging_run_stops_at_the_same_step(cache: Path) -> None:
    """The paper's design on a softer wrist with ideal tension sources diverges (feedback
    linearisation over-cancels the softer spring): both plants stop at the same step."""
    model, rig = NOMINAL, ideal_preset()
    plant = replace(model, stiffness=0.35)
    path = LinePath(paper_scenario("ulnar").reference)
    a, b = (
        simulate_rig(p, make_controller("paper", model, 0.0, rig), path, rig, 7.0)
        for p in (plant, CompiledCCPlant(plant, cache))
    )
    assert a.diverged_at is not None and a.diverged_at < 7.0
    assert b.diverged_at == a.diverged_at and b.divergence == a.divergence
    np.testing.assert_allclose(b.ux, a.ux, rtol=0, atol=1e-9)
