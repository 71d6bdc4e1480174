"""The paper's simulation study: figures met, and the log consistent with the model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from softwrist.control.inverse_dynamics import IDMPC, IDMPCSettings
from softwrist.model.compiled import CompiledWrist
from softwrist.model.dynamics import tip_jacobian
from softwrist.model.params import WristParams
from softwrist.simulation.closed_loop import simulate
from softwrist.simulation.metrics import compute_metrics
from softwrist.simulation.scenarios import MOTIONS, paper_scenario
from softwrist.simulation.study import PAPER_FIGURES, with_payload

WRIST = WristParams()


def run(motion: str, wrist: WristParams = WRIST, **kw):  # type: ignore[no-untyped-def]
    sc = paper_scenario(motion, **kw)
    return simulate(wrist, IDMPC(wrist, IDMPCSettings(), gamma=sc.gamma), sc)


@pytest.mark.parametrize("motion", list(MOTIONS))
def test_paper_figures_are_met(motion: str) -> None:
    r = run(motion)
    m = compute_metrics(r)
    assert m.rmse_rad <= PAPER_FIGURES["rmse_rad"]
    assert m.settling_time_s is not None and m.settling_time_s <= PAPER_FIGURES["settling_time_s"]
    assert m.steady_state_error_rad <= PAPER_FIGURES["steady_state_error_rad"]
    assert m.solver_failures == 0 and m.unreachable_points == 0
    # the motion stays in its plane
    g = MOTIONS[motion]
    moving = r.alpha > 1e-3
    assert np.max(np.abs(np.angle(np.exp(1j * (r.gamma[moving] - g))))) < 1e-9


def test_logged_tensions_reproduce_the_logged_angle() -> None:
    """Integrate the plant open loop with the logged tensions (RK4 at 20 kHz, tensions
    linearly interpolated from the 1 kHz log) and compare with the logged alpha."""
    r = run("flexion", duration=2.0)
    plant = CompiledWrist(WRIST)
    h = 5e-5
    x = np.zeros(4)
    tens = r.tensions

    def acc(t: float, s: np.ndarray) -> np.ndarray:
        f = np.array([np.interp(t, r.t, tens[:, i]) for i in range(tens.shape[1])])
        q = plant.B @ f
        return np.array([s[2], s[3], *plant.acceleration(s[0], s[1], s[2], s[3], q[0], q[1])])

    alpha = [0.0]
    for k in range(round(2.0 / h)):
        t = k * h
        k1 = acc(t, x)
        k2 = acc(t + h / 2, x + h / 2 * k1)
        k3 = acc(t + h / 2, x + h / 2 * k2)
        k4 = acc(t + h, x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if (k + 1) % 20 == 0:
            alpha.append(math.hypot(x[0], x[1]))
    alpha_arr = np.asarray(alpha)
    # the open-loop plant is an undamped 31 Hz oscillator excited by the interpolation error of
    # the 1 kHz log; the logged trajectory must still be reproduced far below the RMSE
    assert np.max(np.abs(alpha_arr - r.alpha)) < 2e-4
    assert np.sqrt(np.mean((alpha_arr - r.alpha) ** 2)) < 5e-5


def test_disturbance_with_the_hand_recovers() -> None:
    hand = with_payload(WRIST, True)
    r = run("ulnar", hand, disturbance=True)
    m = compute_metrics(r)
    assert m.recovery_time_s is not None and 0.1 < m.recovery_time_s < 4.0
    assert m.peak_error_rad > 5e-3  # the pulse is felt
    # the pulse delivers the impulse J^T f dt of a 2 N, 10 ms force at the tip
    i0, i1 = np.searchsorted(r.t, [2.0, 2.01])
    assert np.max(r.tip_force[i0:i1]) == pytest.approx(2.0)
    assert np.all(r.tip_force[: i0 - 1] == 0) and np.all(r.tip_force[i1 + 1 :] == 0)


def test_tip_force_direction_is_normal_to_the_tangent() -> None:
    from softwrist.model.kinematics import rotation_from_curvature
    from softwrist.simulation.closed_loop import tip_force_vector

    u = np.array([0.5, 0.2])
    f = tip_force_vector(u, 2.0, "in-plane")
    tangent = rotation_from_curvature(*u)[:, 2]
    assert abs(f @ tangent) < 1e-14 and np.linalg.norm(f) == pytest.approx(2.0)
    q = tip_jacobian(u, WRIST).T @ f
    assert q @ u > 0  # pushes towards larger bending
    assert abs(q @ np.array([-u[1], u[0]])) < 1e-12  # no out-of-plane component


def test_paper_printed_model_costs_an_order_of_magnitude() -> None:
    from softwrist.io.config import load_wrist

    printed = load_wrist("paper-printed")
    sc = paper_scenario("ulnar")
    good = compute_metrics(simulate(WRIST, IDMPC(WRIST, IDMPCSettings()), sc))
    bad = compute_metrics(simulate(WRIST, IDMPC(printed, IDMPCSettings()), sc))
    assert bad.rmse_rad > 5 * good.rmse_rad  # docs/model.md 9.3: 2.5e-2 against 2.3e-3
