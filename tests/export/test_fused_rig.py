"""The fused rig loop (compiled plant + exported C controller in one C call) against the rig
loop's Python reference: the Python plant CCPlant with the Python design."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from softwrist.control.paths import CirclePath, LinePath
from softwrist.errors import ConfigError
from softwrist.export.compiled_plant import CompiledCCPlant
from softwrist.export.compiled_rig import FusedRig, camera_draws
from softwrist.export.registry import c_factory
from softwrist.model.params import PayloadParams, WristParams
from softwrist.simulation.controllers import make_controller
from softwrist.simulation.plant import CCPlant
from softwrist.simulation.results import SimResult
from softwrist.simulation.rig import Camera, RigSettings, ideal_preset, rig_preset
from softwrist.simulation.rig_loop import simulate_rig
from softwrist.simulation.scenarios import Disturbance, SensorSettings, paper_scenario

WRIST = WristParams()
HAND = WristParams(payload=PayloadParams())
ULNAR = LinePath(paper_scenario("ulnar").reference, 0.0)
FIELDS = ("alpha", "alpha_dot", "gamma", "ux", "uy", "alpha_meas", "alpha_est", "v", "tensions")


def _pair(
    cache: Path,
    design: str,
    model: WristParams,
    plant: WristParams,
    rig: RigSettings,
    path: LinePath | CirclePath,
    duration: float,
    disturbance: Disturbance | None = None,
) -> tuple[SimResult, SimResult]:
    """The Python reference's run and the fused loop's."""
    ref = simulate_rig(
        CCPlant(plant), make_controller(design, model, 0.0, rig), path, rig, duration, disturbance
    )
    fast_plant = CompiledCCPlant(plant, cache)
    ctrl = c_factory(design, cache)(model, 0.0, rig)
    assert isinstance(fast_plant.fused_loop(ctrl, rig), FusedRig)  # the fused path runs
    fast = simulate_rig(fast_plant, ctrl, path, rig, duration, disturbance)
    return ref, fast


def _assert_same(ref: SimResult, fast: SimResult, tol: float = 1e-9) -> None:
    """Equal to ``tol`` absolute, or relative where a signal is larger than 1 (a run thrown
    past the limit grows the rounding of the two controllers' arithmetic with its state)."""
    assert fast.t.shape == ref.t.shape and np.array_equal(fast.t, ref.t)
    for name in FIELDS:
        a, b = getattr(ref, name), getattr(fast, name)
        assert np.array_equal(np.isnan(a), np.isnan(b)), name
        diff = np.angle(np.exp(1j * (a - b))) if name == "gamma" else a - b  # atan2 wraps
        assert np.nanmax(np.abs(diff) / np.maximum(np.abs(a), 1.0)) <= tol, name
    assert np.array_equal(fast.step_t, ref.step_t)
    assert np.array_equal(fast.step_ok, ref.step_ok)
    assert (ref.diverged_at, ref.divergence) == (fast.diverged_at, fast.divergence)


@pytest.mark.parametrize("design", ["robust", "paper"])
def test_the_move_on_the_rig_equals_the_python_loop(build_cache: Path, design: str) -> None:
    """Steppers, 30 Hz camera, 33 ms latency, 1 mrad noise, 2 % dropped frames."""
    rig = rig_preset(seed=11)
    ref, fast = _pair(build_cache, design, WRIST, replace(WRIST, stiffness=0.4), rig, ULNAR, 1.6)
    _assert_same(ref, fast)
    assert np.isnan(ref.alpha_meas[0])  # no frame has arrived at t = 0
    assert abs(ref.alpha[-1] - ref.alpha_ref[-1]) < 0.2 * ref.alpha_ref[-1]  # it moved there
    assert np.any(np.diff(ref.tensions, axis=0) != 0)  # the steppers moved


def test_the_pulse_equals_the_python_loop(build_cache: Path) -> None:
    rig = rig_preset(seed=3)
    d = Disturbance(start=0.8)
    ref, fast = _pair(build_cache, "robust", HAND, HAND, rig, ULNAR, 1.3, d)
    _assert_same(ref, fast)
    after = ref.t >= d.start
    kick = np.max(np.abs(np.diff(ref.alpha_dot[after][:40])))
    assert kick > 10 * np.max(np.abs(np.diff(ref.alpha_dot[~after][-40:])))  # it pushed


def test_the_circle_equals_the_python_loop(build_cache: Path) -> None:
    rig = rig_preset(seed=5)
    path = CirclePath(gamma0=0.3)
    ref, fast = _pair(build_cache, "robust", WRIST, WRIST, rig, path, 2.2)
    _assert_same(ref, fast)
    assert np.ptp(ref.gamma[ref.t > 1.7]) > 0.5  # the azimuth turned


def test_exact_feedback_and_an_ideal_source_equal_the_python_loop(build_cache: Path) -> None:
    ref, fast = _pair(build_cache, "robust", WRIST, WRIST, ideal_preset(), ULNAR, 1.5)
    _assert_same(ref, fast)
    assert np.array_equal(fast.alpha_meas, fast.alpha)


def test_progress_is_reported_as_the_python_loop_reports_it(build_cache: Path) -> None:
    rig = rig_preset()
    times: dict[str, list[float]] = {"python": [], "fused": []}
    simulate_rig(CCPlant(WRIST), make_controller("robust", WRIST, 0.0, rig), ULNAR, rig, 0.35,
                 progress=times["python"].append)  # fmt: skip
    fast = simulate_rig(CompiledCCPlant(WRIST, build_cache), c_factory("robust", build_cache)(
        WRIST, 0.0, rig), ULNAR, rig, 0.35, progress=times["fused"].append)  # fmt: skip
    assert times["fused"] == times["python"] == pytest.approx([0.0, 0.1, 0.2, 0.3])
    assert fast.t[-1] == pytest.approx(0.35)


def test_another_camera_seed_is_another_run(build_cache: Path) -> None:
    """The comparison can fail: the noise reaches the rows."""
    a = simulate_rig(CompiledCCPlant(WRIST, build_cache), c_factory("robust", build_cache)(
        WRIST, 0.0, rig_preset(1)), ULNAR, rig_preset(1), 1.0)  # fmt: skip
    b = simulate_rig(CompiledCCPlant(WRIST, build_cache), c_factory("robust", build_cache)(
        WRIST, 0.0, rig_preset(2)), ULNAR, rig_preset(2), 1.0)  # fmt: skip
    assert np.nanmax(np.abs(a.alpha_meas - b.alpha_meas)) > 1e-4


def test_a_diverging_run_stops_at_the_same_step_for_the_same_reason(build_cache: Path) -> None:
    """A controller whose model is twenty times too stiff throws the wrist past the limit."""
    model = replace(WRIST, stiffness=WRIST.stiffness * 20)
    ref, fast = _pair(build_cache, "robust", model, WRIST, ideal_preset(), ULNAR, 1.0)
    assert ref.diverged_at is not None and ref.diverged_at < 0.5
    assert "beyond" in str(ref.divergence)
    _assert_same(ref, fast)


def test_the_camera_draws_are_the_cameras() -> None:
    sensor = SensorSettings(rate_hz=30.0, noise_std=2e-3, dropout=0.3, seed=9)
    cam = Camera(sensor)
    keep, noise = camera_draws(sensor, 200)
    for i in range(200):
        cam.expose(i / 30.0, np.zeros(2))
        got = cam.receive(i / 30.0 + 1.0)
        assert (got is not None) == bool(keep[i])
        if got is not None:
            assert np.array_equal(got.u, noise[i])
    assert 30 < np.count_nonzero(keep == 0) < 90  # about 30 % dropped


def test_only_an_exported_controller_is_fused(build_cache: Path) -> None:
    rig = rig_preset()
    plant = CompiledCCPlant(WRIST, build_cache)
    assert plant.fused_loop(make_controller("robust", WRIST, 0.0, rig), rig) is None
    gravity = CompiledCCPlant(replace(WRIST, gravity_on=True), build_cache)
    assert gravity.fused_loop(c_factory("robust", build_cache)(WRIST, 0.0, rig), rig) is None


def test_a_plant_with_other_tendons_is_a_one_line_error(build_cache: Path) -> None:
    rig = rig_preset()
    ctrl = c_factory("robust", build_cache)(WRIST, 0.0, rig)
    three = replace(
        WRIST, tendons=replace(WRIST.tendons, angles=(0.0, 2.0944, 4.18879), labels=(1, 2, 3))
    )
    with pytest.raises(ConfigError, match=r"^the controller drives 4 tendons, the plant has 3$"):
        simulate_rig(CompiledCCPlant(three, build_cache), ctrl, ULNAR, rig, 1.0)


@pytest.mark.parametrize("duration", [0.0, -1.0, float("nan")])
def test_a_bad_duration_is_a_one_line_error(build_cache: Path, duration: float) -> None:
    rig = rig_preset()
    ctrl = c_factory("robust", build_cache)(WRIST, 0.0, rig)
    with pytest.raises(ConfigError, match=r"^duration = .* s must be > 0$"):
        simulate_rig(CompiledCCPlant(WRIST, build_cache), ctrl, ULNAR, rig, duration)
