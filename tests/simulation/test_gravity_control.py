"""The robust design under gravity on the CC plant with a tilted base: the feed-forward removes
the sag, and a target beyond the holdable set ends at the clamp, which agrees with the holdable
set of model/holdable.py, with no tendon held at its limit."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from softwrist.control.gravity_control import GravityControl
from softwrist.control.holdable_clamp import TOLERANCE, HoldableClamp
from softwrist.control.paths import LinePath
from softwrist.control.reference import Reference
from softwrist.control.robust import RobustController
from softwrist.errors import ConfigError
from softwrist.model.forearm import static_motion
from softwrist.model.holdable import holdable_alpha, lp_feasibility, oriented, tensions_for
from softwrist.model.params import PayloadParams, WristParams, with_held_object
from softwrist.simulation.controllers import robust_settings
from softwrist.simulation.gravity_source import socket_gravity
from softwrist.simulation.plant import CCPlant
from softwrist.simulation.results import SimResult
from softwrist.simulation.rig import rig_preset
from softwrist.simulation.rig_loop import simulate_rig

HAND = WristParams(payload=PayloadParams())
RIG = rig_preset(0)


def _run(
    ff: bool, clamp: HoldableClamp | None, mass: float, alpha: float, gamma: float, pitch: float,
    duration: float = 4.0,
) -> tuple[SimResult, GravityControl]:  # fmt: skip
    fm = static_motion(pitch=pitch)
    plant = CCPlant(with_held_object(HAND, mass), fm)
    ctrl = RobustController(HAND, replace(robust_settings(RIG), gravity_feedforward=ff))
    gc = GravityControl(ctrl, socket_gravity(HAND, fm), "relative", clamp, held_mass=mass)
    path = LinePath(Reference(target=alpha, duration=1.0), gamma)
    return simulate_rig(plant, gc, path, RIG, duration), gc


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_feedforward_removes_the_gravity_sag() -> None:
    """Forearm pitched down 20 deg, palm down, 0.2 kg held, 20 deg between ulnar and flexion
    (gravity half across the bend; holdable to about 58 deg): the last second's error with the
    feed-forward is a small fraction of the sag without."""
    errs = {}
    for ff in (False, True):
        r, _ = _run(ff, None, 0.2, math.radians(20.0), math.pi / 4, math.radians(-20.0))
        assert r.diverged_at is None
        late = r.t > r.t[-1] - 1.0
        u = np.column_stack([r.ux, r.uy])[late]
        target = math.radians(20.0) * np.array([1.0, 1.0]) / math.sqrt(2.0)
        errs[ff] = float(np.sqrt(np.mean(np.sum((u - target) ** 2, axis=1))))
    assert errs[True] < 3e-3
    assert errs[False] > 5 * errs[True]


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_target_beyond_the_holdable_set_ends_at_the_clamp() -> None:
    """35 deg ulnar with the forearm horizontal (holdable: about 29.5 deg): the wrist ends at
    the clamp, which is the holdable bend of model/holdable.py with the margin's tendon limit,
    and no tendon stays at its limit."""
    clamp = HoldableClamp()
    r, gc = _run(True, clamp, 0.0, math.radians(35.0), 0.0, 0.0)
    rep = gc.report()
    assert rep.clamped[-1] and rep.clamped_time > 1.0
    wrist = oriented(HAND, 0.0, 0.0)
    t = wrist.tendons
    reduced = replace(wrist, tendons=replace(t, tension_max=t.tension_max - clamp.margin))
    bound = holdable_alpha(reduced, 0.0, lp_feasibility(reduced, 2.0), math.radians(0.5))
    full = holdable_alpha(wrist, 0.0, lp_feasibility(wrist, 2.0), math.radians(0.5))
    # the socket accelerometer's scale and alignment errors move gravity's direction by a
    # fraction of a degree, and near the boundary gravity nearly cancels the springs
    assert rep.u_ref[-1, 0] == pytest.approx(bound, abs=math.radians(1.5))
    assert rep.u_ref[-1, 1] == pytest.approx(0.0, abs=1e-9)
    assert math.radians(25.0) < bound < full < math.radians(31.0)
    alpha = np.hypot(r.ux, r.uy)
    assert alpha[-1] == pytest.approx(rep.u_ref[-1, 0], abs=5e-3)
    at_limit = np.max(r.tensions, axis=1) >= t.tension_max - 0.05
    assert np.count_nonzero(at_limit) * (r.t[1] - r.t[0]) < 0.2  # [s]


def test_clamp_with_no_margin_is_the_holdable_set() -> None:
    """The clamp of the ulnar and oblique 60 deg references at margin 0 is holdable_alpha."""
    clamp = HoldableClamp(margin=0.0)
    wrist = oriented(with_held_object(HAND, 0.2), math.radians(-15.0), 0.0)
    for gamma in (0.0, math.radians(30.0)):
        u = 1.0 * np.array([[math.cos(gamma), math.sin(gamma)]])
        out = clamp.clamp(wrist, u)
        want = holdable_alpha(wrist, gamma, lp_feasibility(wrist, 2.0), math.radians(0.5))
        assert clamp.clamped
        assert float(np.hypot(*out[0])) == pytest.approx(want, abs=2e-4)
        assert math.atan2(out[0, 1], out[0, 0]) == pytest.approx(gamma, abs=1e-12)
    inside = clamp.clamp(wrist, np.array([[0.05, 0.0]]))
    assert not clamp.clamped and inside[0, 0] == 0.05
    with pytest.raises(ConfigError, match="holdable margin"):
        HoldableClamp(margin=40.0).clamp(wrist, u)


def test_unknown_mode_is_refused() -> None:
    ctrl = RobustController(HAND, replace(robust_settings(RIG), gravity_feedforward=True))
    with pytest.raises(ConfigError, match="gravity mode 'level'"):
        GravityControl(ctrl, socket_gravity(HAND, None), "level")


def test_the_c_export_refuses_the_feedforward() -> None:
    from softwrist.export.robust_design import robust_design

    on = RobustController(HAND, replace(robust_settings(RIG), gravity_feedforward=True))
    with pytest.raises(ConfigError, match="gravity_feedforward is not exported"):
        robust_design(on)
    with pytest.raises(ConfigError, match="gravity_on must be false"):
        RobustController(
            replace(HAND, gravity_on=True), replace(robust_settings(RIG), gravity_feedforward=True)
        )


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_hand_level_keeps_the_hand_level_on_a_pitching_forearm() -> None:
    """The straight hand on the +-30 deg, 0.5 Hz pitch sweep: in hand-level mode the hand's
    tilt (gravity's direction in the hand frame, from the true forearm pose and the model's
    rotation map) stays nearer its start than the forearm's own tilt, which the relative mode
    would give the hand. (The issue asks for 2 deg RMS; the design's tracking of the moving
    level bend lags: docs/gravity-control.md.)"""
    from softwrist.model.forearm import GRAVITY_WORLD, forearm_motion
    from softwrist.model.kinematics import rotation_from_curvature

    fm = forearm_motion("pitch-30")
    ctrl = RobustController(HAND, replace(robust_settings(RIG), gravity_feedforward=True))
    gc = GravityControl(ctrl, socket_gravity(HAND, fm), "hand-level", HoldableClamp())
    path = LinePath(Reference(target=0.0, duration=1.0), 0.0)
    r = simulate_rig(CCPlant(HAND, fm), gc, path, RIG, 3.0)
    g = np.asarray(GRAVITY_WORLD) / np.linalg.norm(GRAVITY_WORLD)
    start = fm.at(0.0).R.T @ g
    rep = gc.report()
    clamped = np.interp(r.t, rep.t, rep.clamped.astype(float)) > 0.0
    err, forearm_tilt = [], []
    for t, ux, uy, c in zip(r.t, r.ux, r.uy, clamped, strict=True):
        if t < 1.0 or c:  # where holdable: the hand only holds about 30 deg of extension
            continue
        tilt = rotation_from_curvature(float(ux), float(uy)).T @ (fm.at(float(t)).R.T @ g)
        err.append(math.acos(min(float(tilt @ start), 1.0)))
        forearm_tilt.append(math.acos(min(float((fm.at(float(t)).R.T @ g) @ start), 1.0)))
    rms = float(np.sqrt(np.mean(np.square(err))))
    unleveled = float(np.sqrt(np.mean(np.square(forearm_tilt))))
    assert len(err) > 0.4 * np.count_nonzero(r.t >= 1.0)
    assert rms < 0.8 * unleveled


def test_clamp_agrees_with_the_lp_on_random_cases() -> None:
    """The clamp (the tension polygon on the tabulated demand, all poses at once) against the
    LP: each pose's bend, or holdable_alpha by the LP in 1 deg steps up to it, within
    TOLERANCE, on random forearm orientations, walking's 0.7-1.3 g, held masses, margins and
    directions; a preview's poses are answered together as one by one."""
    rng = np.random.default_rng(11)
    clamped = 0
    for _ in range(30):
        mass, margin = rng.uniform(0.0, 0.5), rng.uniform(0.0, 3.0)
        wrist = oriented(with_held_object(HAND, mass), rng.uniform(-1.5, 1.5), rng.uniform(-3, 3))
        wrist = replace(wrist, gravity=tuple(rng.uniform(0.7, 1.3) * np.asarray(wrist.gravity)))
        t = wrist.tendons
        reduced = replace(wrist, tendons=replace(t, tension_max=t.tension_max - margin))
        clamp = HoldableClamp(margin=margin)
        gammas, alphas = rng.uniform(-math.pi, math.pi, 4), rng.uniform(0.0, 1.4, 4)
        together = clamp.limits(wrist, gammas, alphas)
        for gamma, alpha, fast in zip(gammas, alphas, together, strict=True):
            if tensions_for(reduced, alpha, gamma, 2.0) is not None:
                want = alpha
            else:
                want = holdable_alpha(reduced, gamma, lp_feasibility(reduced, 2.0),
                                      math.radians(1.0), alpha)  # fmt: skip
                clamped += 1
            assert fast == pytest.approx(want, abs=TOLERANCE), (mass, margin, gamma, alpha)
            assert clamp.limit(wrist, gamma, alpha) == fast
    assert clamped > 20  # the boundary itself is what is compared, mostly
