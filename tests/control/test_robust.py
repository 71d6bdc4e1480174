"""The robust controller: inverse dynamics, observer, and closed loop on a mismatched plant."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.linalg import expm

from softwrist.control.disturbance_observer import DelayedESO, ObserverSettings
from softwrist.control.paths import LinePath
from softwrist.control.robust import RobustController, RobustSettings, inverse_dynamics_u
from softwrist.model.actuation import StepperConfig
from softwrist.model.compiled import CompiledWrist
from softwrist.model.dynamics import actuation_matrix
from softwrist.model.params import PayloadParams, WristParams
from softwrist.simulation.controllers import CONTROLLERS, make_controller
from softwrist.simulation.metrics import compute_metrics
from softwrist.simulation.rig import ActuationSettings, StepperBank, ideal_preset, rig_preset
from softwrist.simulation.rig_loop import simulate_rig
from softwrist.simulation.scenarios import paper_scenario


@pytest.mark.parametrize("hand", [False, True])
def test_inverse_dynamics_inverts_forward_dynamics(hand: bool) -> None:
    cw = CompiledWrist(WristParams(payload=PayloadParams() if hand else None, damping_ratio=0.1))
    rng = np.random.default_rng(0)
    for _ in range(20):
        u, ud, udd = rng.normal(0, 0.4, 2), rng.normal(0, 2, 2), rng.normal(0, 20, 2)
        q = inverse_dynamics_u(cw, u, ud, udd)
        assert np.allclose(cw.acceleration(*u, *ud, *q), udd, rtol=1e-9, atol=1e-9)


def test_static_observer_learns_a_constant_torque() -> None:
    """Quasi-static plant e = (d - d_hat) / K: the integral drives d_hat to d."""
    k = 1.4
    obs = DelayedESO(ObserverSettings(latency_s=0.0, smoothing_s=0.0), 1e-5, k, 0.0, 1e-3)
    assert not obs.dynamic
    d = np.array([0.05, -0.02])
    u_p = np.zeros(2)
    for i in range(3000):
        t = i * 1e-3
        if i % 33 == 0:
            y = u_p + (d - obs.torque(u_p)) / k
            obs.correct(t, t, y, u_p)
        obs.predict(t, u_p)
    assert np.allclose(obs.torque(u_p), d, atol=1e-6)


def test_delayed_observer_with_frames_arriving_after_the_next_exposure() -> None:
    """Linear mass-spring plant, constant unknown torque d, camera 30 Hz with 34 ms latency
    (longer than the frame period: each frame arrives after the next one was exposed). The
    filter must converge to d and to the true deviation: the correction of the frame in
    flight is carried into the record the next frame is compared with, so it is not counted
    twice (counted twice, this loop diverges)."""
    m0, k, dt, d = 3.6e-3, 1.4, 1e-3, 0.05
    settings = ObserverSettings(latency_s=0.034, smoothing_s=0.0, damping_injection=0.0)
    obs = DelayedESO(settings, m0, k, 0.0, dt)
    assert obs.dynamic
    x = np.zeros(2)  # plant (e, e'), no control: the torque acts as is
    a = np.array([[0.0, 1.0, 0.0], [-k / m0, 0.0, d / m0], [0.0, 0.0, 0.0]])
    step = expm(a * dt)  # exact transition of (e, e', 1)
    queue: list[tuple[float, float, float]] = []
    t_next, u_p = 0.0, np.zeros(2)
    for i in range(5000):
        t = i * dt
        while t_next <= t + 1e-12:
            queue.append((t, t + 0.034, x[0]))
            t_next += 1 / 30
        frame = None
        while queue and queue[0][1] <= t + 1e-12:
            frame = queue.pop(0)
        if frame is not None:
            obs.correct(t, frame[0], np.array([frame[2], 0.0]), u_p)
        obs._filt[:] = 0.0  # open loop: nothing of the estimate is applied
        obs.predict(t, u_p)
        obs._filt[:] = 0.0
        x = (step @ np.array([x[0], x[1], 1.0]))[:2]
    assert obs.z[2, 0] == pytest.approx(d, rel=0.01)
    assert abs(obs.z[0, 0] - x[0]) < 2e-3 * abs(x[0]) + 1e-4


def test_smooth_pair_allocation_realises_the_torque_without_corners() -> None:
    """B F = Q (the generalised force of the tensions, docs/model.md 4.2), every tendon at or
    above the pretension, and tensions smooth in Q: along a circle of Q the second
    difference stays of the order of the first one squared (the QP allocator's antagonist
    sits on its bound and has a corner there)."""
    model = WristParams()
    ctrl = RobustController(model, RobustSettings(smooth_width=4.0))
    b = actuation_matrix(model)
    phi = np.linspace(0, 2 * math.pi, 2001)
    q = 0.3 * np.column_stack([np.cos(phi), np.sin(phi)])
    f = np.array([ctrl.allocate(qi) for qi in q])
    assert np.allclose(f @ b.T, q, atol=1e-12)
    assert f.min() >= ctrl.settings.pretension - 1e-12
    h = phi[1] - phi[0]
    curvature = np.abs(np.diff(f, 2, axis=0)) / h**2
    assert curvature.max() < 200.0  # N / rad^2; a corner gives ~ |F'| / h ~ 1e4
    qp = np.array([ctrl.allocator.allocate(qi).tensions for qi in q])
    assert (np.abs(np.diff(qp, 2, axis=0)) / h**2).max() > 1e3  # the QP has corners


def test_stopping_lead_makes_a_stepper_follow_a_moving_target() -> None:
    """The rig's stepper law plans to stop at its target, so it trails a target moving at
    speed s by s^2 / (2 A). Put ahead by s |s| / (2 A) it follows to about a microstep."""
    p = WristParams()
    cfg = StepperConfig()
    spm = cfg.steps_per_metre
    accel = cfg.max_accel_steps_s2 / spm
    speed = 0.02  # m/s, about the travel rate of the 35 deg move
    lags = []
    for lead in (False, True):
        bank = StepperBank(ActuationSettings(mode="stepper", stepper=cfg), p.tendons.count)
        bank.reset(np.zeros(4))
        for i in range(1, 1001):
            t = i * 5e-4
            target = speed * t + (speed * speed / (2 * accel) if lead else 0.0)
            bank.command(np.full(4, target))
            bank.advance(5e-4)
        lags.append(speed * 0.5 - bank.travel[0])
    assert lags[0] == pytest.approx(speed**2 / (2 * accel), rel=0.1)
    assert abs(lags[1]) < 2.0 / spm


def test_registry_names() -> None:
    for name in CONTROLLERS:
        assert make_controller(name, WristParams(), 0.0, rig_preset()).Ts > 0
    with pytest.raises(ValueError, match="unknown controller"):
        make_controller("nope", WristParams())


@pytest.mark.slow
def test_rig_target_soft_spring() -> None:
    """Done-when case: rig preset, plant kb = 0.35 against the model's 0.5 N m/rad."""
    model = WristParams()
    plant = replace(model, stiffness=0.35)
    sc = paper_scenario("ulnar")
    rig = rig_preset()
    r = simulate_rig(plant, make_controller("robust", model, 0.0, rig), LinePath(sc.reference),
                     rig, sc.duration)  # fmt: skip
    m = compute_metrics(r)
    assert m.rmse_rad <= 6e-3
    assert m.settling_time_s is not None and m.settling_time_s <= 1.5
    late = r.t >= sc.duration - 2.0
    assert float(np.mean(np.abs(r.error[late]))) <= 2e-3
    assert math.isfinite(m.peak_error_rad) and m.peak_error_rad < 0.05


@pytest.mark.slow
@pytest.mark.parametrize(("k", "inertia"), [(1.3, 1.0), (1.0, 0.8)])
def test_rig_target_with_the_hand(k: float, inertia: float) -> None:
    """With the 0.4 kg hand (a ~3 Hz undamped mode under a 30 Hz, 33 ms camera): the plants
    that diverged before (stiffer than the model, lighter than the model) meet the targets."""
    model = WristParams(payload=PayloadParams())
    h = model.payload
    assert h is not None
    plant = replace(model, stiffness=model.stiffness * k,
                    payload=replace(h, mass=h.mass * inertia, inertia_x=h.inertia_x * inertia))  # fmt: skip
    sc = paper_scenario("ulnar")
    rig = rig_preset()
    r = simulate_rig(plant, make_controller("robust", model, 0.0, rig), LinePath(sc.reference),
                     rig, sc.duration)  # fmt: skip
    m = compute_metrics(r)
    assert m.rmse_rad <= 6e-3
    assert m.settling_time_s is not None and m.settling_time_s <= 1.5
    late = r.t >= sc.duration - 2.0
    assert float(np.max(np.abs(r.error[late]))) <= 3e-3
    assert float(np.mean(np.abs(r.error[late]))) <= 2e-3


@pytest.mark.slow
def test_ideal_preset_exact_feedback() -> None:
    """Ideal tension source with exact feedback every period (``ideal_preset``): the frame
    is compared with the current prior, and the soft plant is tracked to the targets."""
    model = WristParams()
    plant = replace(model, stiffness=0.35)
    sc = paper_scenario("ulnar")
    rig = ideal_preset()
    r = simulate_rig(plant, make_controller("robust", model, 0.0, rig), LinePath(sc.reference),
                     rig, 6.0)  # fmt: skip
    m = compute_metrics(r)
    assert m.rmse_rad <= 2e-3
    assert m.settling_time_s is not None and m.settling_time_s <= 1.5
    assert m.steady_state_error_rad <= 1e-4
