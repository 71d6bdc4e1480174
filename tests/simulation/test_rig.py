"""Rig periphery, 2-D paths and the rig loop, checked against definitions and physical law."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from softwrist.control.paths import CirclePath, LinePath, tip_direction_error
from softwrist.model.actuation import StepperConfig
from softwrist.model.dynamics import actuation_matrix
from softwrist.model.params import PayloadParams, WristParams
from softwrist.simulation.controllers import make_controller
from softwrist.simulation.plant import CCPlant
from softwrist.simulation.rig import ActuationSettings, Camera, StepperBank, rig_preset
from softwrist.simulation.rig_loop import simulate_rig
from softwrist.simulation.scenarios import SensorSettings


def test_camera_latency_rate_and_dropout() -> None:
    cam = Camera(SensorSettings(rate_hz=30.0, latency_s=0.033, dropout=0.25, seed=3))
    got = []
    for k in range(30000):
        t = k * 1e-4
        if cam.due(t):
            cam.expose(t, np.array([t, 0.0]))
        f = cam.receive(t)
        if f is not None:
            got.append((f.t_exposure, t, f.u[0]))
    arr = np.array(got)
    assert np.all(arr[:, 1] - arr[:, 0] >= 0.033 - 1e-9)
    assert np.all(arr[:, 1] - arr[:, 0] < 0.033 + 1e-4 + 1e-9)
    assert np.allclose(arr[:, 2], arr[:, 0])  # noise-free: the frame holds u at exposure
    assert 0.6 < arr.shape[0] / 90 < 0.9  # about 75 % of 90 frames survive


def test_stepper_bank_series_elastic_law_and_speed_limit() -> None:
    p = WristParams()
    b = actuation_matrix(p)
    cfg = StepperConfig()
    bank = StepperBank(ActuationSettings(mode="stepper", stepper=cfg), 4)
    bank.reset(np.full(4, 1e-3))
    u = (0.1, 0.0)
    q = b.T @ np.array(u)
    expected = 2000.0 * np.maximum(np.asarray(bank.travel) - q, 0.0)
    plant = CCPlant(p)
    assert np.allclose(plant.tensions_at(bank.drive, *u), expected)
    assert min(plant.tensions_at(bank.drive, 0.5, 0.0)) == 0.0  # the short tendons go slack
    bank.command(np.full(4, 0.02))
    start = bank.position.copy()
    for _ in range(100):
        bank.advance(1e-3)
    moved = bank.position - start
    assert np.all(moved <= cfg.max_speed_steps_s * 0.1 + 1)
    # from rest the move is limited by the acceleration: d <= A t^2 / 2 while below V
    assert np.all(moved <= 0.5 * cfg.max_accel_steps_s2 * 0.2**2 + 1)
    assert np.all(moved > 0)


@pytest.mark.parametrize("path", [LinePath(gamma=math.radians(45)), CirclePath()])
def test_path_derivatives_match_finite_differences(path: LinePath | CirclePath) -> None:
    t = np.linspace(0.05, 4.0, 200)
    h = 1e-5
    _u, ud, udd = path(t)
    up, _, _ = path(t + h)
    um, _, _ = path(t - h)
    assert np.allclose(ud, (up - um) / (2 * h), atol=1e-5)
    _, udp, _ = path(t + h)
    _, udm, _ = path(t - h)
    assert np.allclose(udd, (udp - udm) / (2 * h), atol=1e-3)


def test_circle_runs_at_the_amplitude_and_rate() -> None:
    c = CirclePath()
    t = np.linspace(c.steady_start, c.steady_start + 2.0, 400)
    u, ud, _ = c(t)
    assert np.allclose(np.hypot(u[:, 0], u[:, 1]), c.amplitude)
    assert np.allclose(np.hypot(ud[:, 0], ud[:, 1]), c.amplitude * 2 * math.pi * c.frequency)


def test_tip_direction_error_closed_forms() -> None:
    a = np.array([[0.3, 0.0]])
    assert tip_direction_error(a, [[0.5, 0.0]])[0] == pytest.approx(0.2)
    # same bending angle, azimuths 90 deg apart: cos(err) = sin^2 a * 0 + cos^2 a
    b = np.array([[0.0, 0.3]])
    assert tip_direction_error(a, b)[0] == pytest.approx(math.acos(math.cos(0.3) ** 2))
    assert tip_direction_error([[0.0, 0.0]], [[0.0, 0.2]])[0] == pytest.approx(0.2)


@pytest.mark.slow
@pytest.mark.parametrize("hand", [False, True])
def test_robust_circle_on_the_rig(hand: bool) -> None:
    """30 deg circumduction at 0.5 Hz on the rig preset, plant kb 0.7 x the model's: the tip
    direction (closed form of the constant-curvature tangent) stays within 1 deg RMS of the
    reference's once the circle runs at full speed, and the bending angle is held."""
    model = WristParams(payload=PayloadParams() if hand else None)
    plant = replace(model, stiffness=0.7 * model.stiffness)
    path = CirclePath()
    rig = rig_preset()
    r = simulate_rig(plant, make_controller("robust", model, 0.0, rig), path, rig, 6.0)
    ur, _, _ = path(r.t)
    steady = r.t >= path.steady_start
    err = tip_direction_error(np.column_stack([r.ux, r.uy]), ur)[steady]
    assert math.degrees(float(np.sqrt(np.mean(err**2)))) <= 1.0
    assert np.allclose(r.alpha[steady], path.amplitude, atol=0.02)
