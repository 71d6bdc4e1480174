"""The planar adapter's one pose policy and rate estimator, in simulation and on the rig alike.

Independent truths: the constant-curvature tendon shortening r (ux cos phi_i + uy sin phi_i)
written out here from the wrist's tendon layout (the travel minus F / k_t must be it, at the
reference or at the measured pose), and the reference move itself (the rig preset's wrist must
follow it under the default policy and stall under the estimated pose, the measurement that
chose the default; docs/controller.md, "Pose policy and rate estimator").
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from softwrist.cli import run_controllers
from softwrist.cli.main import build_parser
from softwrist.control.command import Controller2D, Frame
from softwrist.control.inverse_dynamics import IDMPCSettings
from softwrist.control.paths import LinePath
from softwrist.control.planar_adapter import DEFAULT_POSE, PlanarAdapter, PlanarSettings
from softwrist.control.reference import Reference
from softwrist.model.params import WristParams
from softwrist.simulation.controllers import make_controller
from softwrist.simulation.rig import RigSettings, ideal_preset, rig_preset
from softwrist.simulation.study import Case, run_case

MODEL = WristParams()
MOVE = Reference(kind="quintic", target=math.radians(35.0), duration=1.3)


def _shortening(u: np.ndarray) -> np.ndarray:
    """Tendon path shortening of the CC wrist at curvature u (2,) [m], shape (N_t,)."""
    r, phi = MODEL.tendons.radius, np.asarray(MODEL.tendons.angles)
    return np.array([r * (u[0] * math.cos(p) + u[1] * math.sin(p)) for p in phi])


def test_one_default_in_simulation_and_on_the_rig() -> None:
    assert DEFAULT_POSE == "reference"
    assert PlanarSettings().pose == DEFAULT_POSE and PlanarSettings().estimator is None
    for rig in (ideal_preset(), rig_preset()):
        c = make_controller("paper", MODEL, 0.3, rig)
        assert isinstance(c, PlanarAdapter)
        assert c.settings.pose == DEFAULT_POSE and c.kf is None
    run = run_controllers.make_controller("paper", MODEL, 0.3)
    assert isinstance(run, PlanarAdapter)
    assert run.settings.pose == DEFAULT_POSE and run.kf is None  # no override on the rig
    other = run_controllers.make_controller("paper", MODEL, 0.3, pose="estimated")
    assert isinstance(other, PlanarAdapter) and other.settings.pose == "estimated"
    args = build_parser().parse_args(["run", "--virtual"])
    assert args.pose_source is None  # softwrist run takes the registry's default


@pytest.mark.parametrize("pose", ["reference", "estimated"])
def test_travel_is_the_tendon_shortening_at_the_pose_plus_the_stretch(pose: str) -> None:
    gamma = 0.7
    rig = rig_preset()
    c = make_controller("paper", MODEL, gamma, rig, pose=pose)  # type: ignore[arg-type]
    assert isinstance(c, PlanarAdapter)
    path = LinePath(MOVE, gamma)
    c.reset(path)
    e = np.array([math.cos(gamma), math.sin(gamma)])
    k_t = rig.actuation.spring.k_t_n_per_m
    rng = np.random.default_rng(5)
    checked = 0
    for k in range(1500):
        t = k * 1e-3
        u_meas = path(np.array([t]))[0][0] * 0.8 + rng.normal(0.0, 1e-3, 2)
        cmd = c.update(t, Frame(t, u_meas))
        if k % 100:
            continue
        a = float(e @ path(np.array([t]))[0][0]) if pose == "reference" else float(e @ u_meas)
        stretch = cmd.tensions / k_t
        np.testing.assert_allclose(cmd.travel - stretch, _shortening(a * e), rtol=0, atol=1e-15)
        checked += 1
    assert checked == 15


def test_pose_bound_clips_the_reference_pose() -> None:
    bound = math.radians(40.0)
    c = make_controller("paper", MODEL, 0.0, rig_preset(), alpha_max=bound)
    assert isinstance(c, PlanarAdapter)
    path = LinePath(Reference(kind="step", target=math.radians(60.0)))
    c.reset(path)
    cmd = c.update(0.5, Frame(0.5, np.zeros(2)))
    pose = np.array([bound - 0.03, 0.0])
    k_t = rig_preset().actuation.spring.k_t_n_per_m
    np.testing.assert_allclose(cmd.travel - cmd.tensions / k_t, _shortening(pose), atol=1e-15)


def _rig_move(pose: str) -> tuple[float, float, float | None]:
    case = Case("move", "ulnar", MODEL, MODEL, IDMPCSettings(), MOVE, duration=4.0,
                preset="rig", design="paper")  # fmt: skip

    def make(model: WristParams, gamma: float, rig: RigSettings) -> Controller2D:
        return make_controller("paper", model, gamma, rig, pose=pose)  # type: ignore[arg-type]

    _, m = run_case(case, make=make)
    return m.rmse_rad, m.steady_state_error_rad, m.settling_time_s


def test_the_default_follows_the_rig_move_where_the_estimated_pose_stalls() -> None:
    rmse, final, settling = _rig_move(DEFAULT_POSE)
    assert rmse < 2.5e-2 and final < 1.2e-2  # measured: 1.5e-2, 5e-3 (bench_pose_policy)
    assert settling is not None and settling < 2.0
    stalled, stalled_final, _ = _rig_move("estimated")
    assert stalled > 0.2 and stalled_final > 0.2  # measured: 0.55, 0.6 (barely moves)
