"""The friction compensation once the plan rests: its direction from the camera's filtered
error (``RobustSettings.friction_error``), and on the twin the bare wrist it keeps on target
(docs/twin.md)."""

from __future__ import annotations

import math
from dataclasses import replace
from functools import partial

import numpy as np
import pytest

from softwrist.control.command import Frame
from softwrist.control.disturbance_observer import FRAME_ERROR_GAIN, DelayedESO, ObserverSettings
from softwrist.control.paths import LinePath
from softwrist.control.reference import Reference
from softwrist.control.robust import RobustController, RobustSettings
from softwrist.io.config import load_wrist
from softwrist.io.controller_config import load_controller
from softwrist.model.params import WristParams
from softwrist.simulation.controllers import robust_settings
from softwrist.simulation.mjcf import twin_paper_rig
from softwrist.simulation.rig import RigSettings
from softwrist.simulation.study import Case, run_case

MU = 0.2
WRIST = WristParams()
IDENTIFIED = replace(WRIST, tendons=replace(WRIST.tendons, friction=MU))
TARGET = math.radians(35.0)
PATH = LinePath(Reference(kind="quintic", target=TARGET, duration=1.3), 0.0)


def test_the_frame_error_is_the_innovation_filtered_over_frames() -> None:
    # A static observer without gain to the estimate (a stiff wrist) and frames a constant
    # 2 mrad off the plan: e_bar after n frames is 2e-3 (1 - (1 - g)^n), g = 0.2.
    settings = ObserverSettings(latency_s=0.0, smoothing_s=0.0, stiffness_gain=0.0)
    obs = DelayedESO(settings, 1e-6, 1e3, 0.0, 1e-3)
    assert not obs.dynamic
    plan = np.array([0.3, -0.1])
    off = np.array([2e-3, -1e-3])
    for n in range(1, 6):
        obs.correct(0.0, 0.0, plan + off, plan)
        obs.z[2] = 0.0  # keep the estimate at the plan: the innovation stays `off`
        np.testing.assert_allclose(obs.frame_error, off * (1 - (1 - FRAME_ERROR_GAIN) ** n))
    obs.reset()
    assert not obs.frame_error.any()


def hold_with_error(settings: RobustSettings, error: np.ndarray) -> tuple[np.ndarray, ...]:
    """Tensions at rest at the target after frames ``error`` (2,) [rad] off the plan, and the
    same controller's tensions without friction compensation; the plan u_p, u_p', B and e_bar."""
    out, ctrls = [], []
    for s in (settings, replace(settings, friction=0.0)):
        ctrl = RobustController(IDENTIFIED, s)
        ctrl.reset(PATH)
        cmd = None
        for k in range(2001):  # the plan is at rest long before 2 s
            t = k * 1e-3
            u = PATH(np.array([t]))[0][0]
            cmd = ctrl.update(t, Frame(t, u + error if t > 1.8 else u))
        assert cmd is not None
        out.append(cmd.tensions)
        ctrls.append(ctrl)
    u, ud, _ = ctrls[0].plan(2.0)
    assert np.linalg.norm(ud) < 1e-6
    return out[0], out[1], u, ud, ctrls[0].B, ctrls[0].observer.frame_error


def test_at_rest_the_compensation_pulls_towards_the_target() -> None:
    s = RobustSettings(step_size=0.0, observer=ObserverSettings(latency_s=0.0))
    # The wrist 3 mrad past the target along the bend (the twin's friction held it there).
    error = 3e-3 * np.array([1.0, 0.0])
    f1, f0, u, ud, b, e_bar = hold_with_error(s, error)
    extra = b @ (f1 - f0)  # the torque the compensation adds [N m]
    assert extra[0] < -0.01 * abs(float((b @ f0)[0])) and abs(extra[1]) < 1e-9
    # The filtered innovation points along the frames' error (smaller: with a frame every
    # step the static observer's estimate takes most of it).
    assert 0.0 < e_bar[0] <= error[0] and e_bar[1] == 0.0
    # Each tendon's motor tension is F e^(mu w sigma), sigma = tanh(B_i^T u_p' / v_f -
    # B_i^T e_bar / (b_max h)), the plan's rate ~1e-8 rad/s here: the tendons on the error's
    # side (b_x < 0: they shorten to bend the wrist back) pull harder, the others pay out.
    rest = b.T @ ud / s.friction_speed
    assert np.abs(rest).max() < 1e-4
    sigma = np.tanh(rest - (b.T @ e_bar) / (np.abs(b).max() * s.friction_error))
    np.testing.assert_allclose(f1, f0 * np.exp(MU * math.hypot(*u) * sigma), rtol=1e-9)
    assert np.all((f1 > f0) == (b[0] < 0))
    # friction_error = 0: the plan's rate alone, zero at rest: no compensation.
    f_off, f0_off, *_ = hold_with_error(replace(s, friction_error=0.0), error)
    np.testing.assert_allclose(f_off, f0_off, rtol=1e-6)


def test_friction_error_is_checked() -> None:
    with pytest.raises(ValueError, match="robust.friction_error"):
        RobustSettings(friction_error=-1e-3)


def _robust(
    overrides: dict[str, float], model: WristParams, gamma: float, rig: RigSettings
) -> RobustController:
    del gamma
    return RobustController(model, replace(robust_settings(rig), **overrides))


@pytest.mark.slow
def test_the_bare_wrist_on_the_twin_stays_on_target_against_friction() -> None:
    """The bare wrist, twin with the paper-rig imperfections at mu 0.2, the friction identify
    reads of it (0.149): the move ends within 1e-3 rad of the target and stays there; with
    the compensation's direction from the plan alone the integrator hunts across the band the
    friction holds (+-5e-3 rad measured)."""
    cs = load_controller(None)
    wrist = load_wrist(None)
    wrist = replace(wrist, tendons=replace(wrist.tendons, friction=0.149))
    ref = Reference(kind="quintic", target=cs.reference.target, duration=cs.reference.move_time)
    twin = replace(twin_paper_rig(), friction=MU, stiffness_scale=1.0, stiffness_spread=0.0)
    case = Case("bare mu 0.2", "ulnar", wrist, wrist, cs.controller, ref, 5.0, preset="rig",
                twin=twin)  # fmt: skip
    late = {}
    for h in (3e-3, 0.0):
        result, _ = run_case(case, make=partial(_robust, {"friction_error": h}))
        late[h] = float(np.max(np.abs(result.alpha - result.alpha_ref)[result.t >= 3.0]))
    assert late[3e-3] < 1e-3
    assert late[0.0] > 2.5e-3
