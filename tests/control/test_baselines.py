"""Baseline controllers: tracking, limits, and each law against its closed form."""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, replace

import numpy as np
import pytest

from softwrist.control.baselines import BaselineRig, make_baseline
from softwrist.control.baselines.computed_torque import ComputedTorque, ComputedTorqueGains
from softwrist.control.baselines.estimator import LatencyKalman
from softwrist.control.baselines.mrac import MRAC, MRACGains
from softwrist.control.baselines.pi_travel import PITravel
from softwrist.control.baselines.sliding_mode import SlidingMode, SlidingModeGains
from softwrist.control.paths import LinePath
from softwrist.errors import ConfigError
from softwrist.model.params import PayloadParams, WristParams
from softwrist.simulation.rig import ActuationSettings, RigSettings, ideal_preset
from softwrist.simulation.rig_loop import simulate_rig
from softwrist.simulation.scenarios import paper_scenario

HAND = WristParams(payload=PayloadParams())
IDEAL = BaselineRig()  # tension source, exact measurement every 1 ms
EXACT_STEPPER = RigSettings(ActuationSettings(mode="stepper"), name="exact-stepper")
MOVE = LinePath(paper_scenario("ulnar").reference)


@dataclass(frozen=True)
class Frame:
    t_exposure: float
    u: np.ndarray


class StepPath:
    """u_ref = u1 for t > t1, else 0 (r' = r'' = 0): an initial error for the decay tests."""

    def __init__(self, u1: tuple[float, float], t1: float = 5e-4) -> None:
        self.u1, self.t1 = np.array(u1), t1

    def __call__(self, t):
        tv = np.atleast_1d(np.asarray(t, dtype=float))
        u = np.where((tv > self.t1)[:, None], self.u1, 0.0)
        return u, np.zeros_like(u), np.zeros_like(u)


def _stepper_rig() -> BaselineRig:
    st = EXACT_STEPPER.actuation.stepper
    return BaselineRig(stepper=True, step_size=1.0 / st.steps_per_metre)


def test_pi_travel_static_travel_solves_the_statics_by_hand() -> None:
    model = WristParams()
    ctrl = PITravel(model, BaselineRig(stepper=True, step_size=0.0))
    u = np.array([0.3, -0.1])
    ctrl.reset(lambda t: (np.tile(u, (np.size(t), 1)), np.zeros((np.size(t), 2)),
                          np.zeros((np.size(t), 2))))  # fmt: skip
    cmd = ctrl.update(0.0, None)
    # tendons 45/135/225/315 deg at r: at rest at u the springs pull k_t (x_i - r n_i.u)
    r, k_t = model.tendons.radius, 2000.0
    phi = np.asarray(model.tendons.angles)
    n = np.vstack([np.cos(phi), np.sin(phi)])
    tension = k_t * (cmd.travel - r * n.T @ u)
    np.testing.assert_allclose(r * n @ tension, model.stiffness * u, rtol=1e-12, atol=1e-14)
    # the smooth pair law by hand: pair (45, 225) carries D = kb (ux + uy) / (sqrt2 r)
    d1 = model.stiffness * (u[0] + u[1]) / (math.sqrt(2) * r)
    f1 = 2.0 + 0.5 * (d1 + math.sqrt(d1 * d1 + 16.0))
    deg = np.degrees(phi) % 360
    i45, i225 = int(np.argmin(abs(deg - 45))), int(np.argmin(abs(deg - 225)))
    np.testing.assert_allclose([tension[i45], tension[i225]], [f1, f1 - d1], rtol=1e-12)
    assert np.all(tension > 0)


def test_computed_torque_error_decays_as_the_pd_closed_form() -> None:
    g = ComputedTorqueGains(omega=20.0, zeta=1.0)
    e0, t1 = 0.05, 1e-3  # the first step that sees the reference
    r = simulate_rig(HAND, ComputedTorque(HAND, IDEAL, g), StepPath((e0, 0.0)), ideal_preset(), 0.4)
    for tq in (0.05, 0.1, 0.2, 0.3):
        k = int(np.argmin(np.abs(r.t - tq)))
        tau = r.t[k] - t1
        want = e0 * (1 + g.omega * tau) * math.exp(-g.omega * tau)  # e'' + Kd e' + Kp e = 0
        assert r.alpha_ref[k] - r.alpha[k] == pytest.approx(want, rel=0.03, abs=2e-5)


def test_sliding_mode_reaches_the_surface_in_finite_time() -> None:
    g = SlidingModeGains(lam=10.0, k=20.0, phi=0.05)
    e0, t1 = 0.05, 1e-3
    r = simulate_rig(HAND, SlidingMode(HAND, IDEAL, g), StepPath((e0, 0.0)), ideal_preset(), 0.2)
    s = (r.alpha_dot_ref - r.alpha_dot) + g.lam * (r.alpha_ref - r.alpha)
    s0 = g.lam * e0
    t_reach = t1 + (s0 - g.phi) / g.k  # |s| falls at the constant rate K outside the layer
    mid = int(np.argmin(np.abs(r.t - (t1 + 0.01))))
    assert s[mid] == pytest.approx(s0 - g.k * 0.01, rel=0.03)
    after = r.t >= t_reach + 2e-3
    assert np.all(np.abs(s[after]) <= 1.02 * g.phi)
    assert np.all(np.abs(s[(r.t > t1 + 1e-3) & (r.t < t_reach - 2e-3)]) > g.phi)


def test_mrac_stiffness_converges_to_the_mismatched_plant() -> None:
    plant = replace(HAND, stiffness=1.3 * HAND.stiffness)
    ctrl = MRAC(HAND, IDEAL, MRACGains(lam=10.0, gamma=20.0))
    r = simulate_rig(plant, ctrl, MOVE, ideal_preset(), 3.0)
    assert ctrl.kb_hat == pytest.approx(plant.stiffness, rel=0.01)
    assert abs(r.alpha_ref[-1] - r.alpha[-1]) < 1e-4


@pytest.mark.parametrize("name", ["computed-torque", "sliding-mode", "mrac"])
def test_state_feedback_designs_track_the_move_on_the_ideal_plant(name: str) -> None:
    r = simulate_rig(HAND, make_baseline(name, HAND, IDEAL), MOVE, ideal_preset(), 3.0)
    err = r.alpha_ref - r.alpha
    assert float(np.sqrt(np.mean(err**2))) < 5e-3
    assert abs(err[-1]) < 1e-4
    assert np.all(r.tensions >= 0.0)
    assert np.all(r.tensions <= HAND.tendons.tension_max + 1e-12)


def test_pi_travel_tracks_the_move_on_steppers_with_exact_feedback() -> None:
    model = WristParams(damping_ratio=0.2)
    ctrl = make_baseline("pi-travel", model, _stepper_rig())
    r = simulate_rig(model, ctrl, MOVE, EXACT_STEPPER, 3.0)
    err = r.alpha_ref - r.alpha
    assert float(np.sqrt(np.mean(err**2))) < 1e-2  # no dynamics feedforward: it lags the move
    assert abs(err[-1]) < 2e-3  # the README's final-error target; the integral is slow (Ki 1/s)
    assert np.all(r.tensions >= 0.0)


def test_allocation_is_one_sided_and_limited() -> None:
    ctrl = ComputedTorque(WristParams(), IDEAL)
    for q in ([0.0, 0.0], [5.0, -3.0], [-0.4, 0.2], [100.0, 100.0]):
        f = ctrl.act.allocate(np.array(q))
        assert np.all(f >= 0.0) and np.all(f <= 30.0)
    f = ctrl.act.allocate(np.array([0.2, 0.1]))
    np.testing.assert_allclose(ctrl.act.B @ f, [0.2, 0.1], rtol=1e-12)


def test_kalman_compensates_the_latency_of_a_ramp() -> None:
    kf = LatencyKalman(1e-3, 1e3, 1e-3)
    w = np.array([0.4, -0.2])  # [rad/s]
    kf.reset(np.zeros(2), np.zeros(2), 0.0)
    pending: list[Frame] = []
    for k in range(2000):
        t = k * 1e-3
        if k % 33 == 0:
            pending.append(Frame(t, w * t))
        while pending and pending[0].t_exposure + 0.033 <= t + 1e-12:
            f = pending.pop(0)
            kf.correct(f.t_exposure, f.u)
        kf.predict(t, np.zeros(2))
    t_now = 2000 * 1e-3
    np.testing.assert_allclose(kf.u, w * t_now, atol=1e-4)
    np.testing.assert_allclose(kf.ud, w, atol=2e-3)


def test_make_baseline_rejects_bad_names_and_gains() -> None:
    with pytest.raises(ConfigError, match="unknown baseline 'pid'"):
        make_baseline("pid", WristParams(), IDEAL)
    with pytest.raises(ConfigError, match="takes ComputedTorqueGains"):
        make_baseline("computed-torque", WristParams(), IDEAL, SlidingModeGains())
    with pytest.raises(ConfigError, match="baseline.Ts"):
        BaselineRig(Ts=0.0)


def test_nmpc_without_casadi_is_a_config_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "casadi", None)
    with pytest.raises(ConfigError, match="needs CasADi"):
        make_baseline("nmpc", WristParams(), IDEAL)


def test_nmpc_tracks_the_move_on_the_ideal_plant() -> None:
    pytest.importorskip("casadi")
    ctrl = make_baseline("nmpc", HAND, IDEAL)
    r = simulate_rig(HAND, ctrl, MOVE, ideal_preset(), 2.0)
    err = r.alpha_ref - r.alpha
    assert float(np.sqrt(np.mean(err**2))) < 5e-3
    assert abs(err[-1]) < 1e-3
    assert r.step_ok.all() and r.step_t.size == 41  # 20 Hz, t = 0 .. 2 s
