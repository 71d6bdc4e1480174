"""The TAC measures against closed forms, the trial set's targets, and a twin trial.

Path efficiency and overshoot of constructed paths (a straight line, a right angle, a
quarter circle, a known overshoot); the trial set's distances and sizes; the summary's counts
and medians by hand; and the default design completing a TAC trial on the MuJoCo twin.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from softwrist.errors import ConfigError
from softwrist.model.params import WristParams
from softwrist.simulation.study import with_payload
from softwrist.simulation.user import TrialScore, UserSettings
from softwrist.simulation.user.live import Preview
from softwrist.simulation.user.tac import (
    TacOutcome,
    TacTask,
    overshoot,
    path_efficiency,
    run_tac_trial,
    summarise,
    tac_trials,
)


def test_path_efficiency_of_known_paths() -> None:
    """A straight line: 1; a right angle of equal legs: 1/sqrt(2); a quarter circle of radius
    r: chord r sqrt(2) over arc r pi / 2; and only the path up to ``until`` counts."""
    t = np.linspace(0.0, 2.0, 2001)
    line = np.column_stack([0.2 * t, 0.1 * t])
    assert path_efficiency(t, line, 2.0) == pytest.approx(1.0, abs=1e-12)
    leg = np.where(t[:, None] <= 1.0, np.column_stack([t, 0 * t]),
                   np.column_stack([np.ones_like(t), t - 1.0]))  # fmt: skip
    assert path_efficiency(t, leg, 2.0) == pytest.approx(1.0 / math.sqrt(2.0), rel=1e-9)
    assert path_efficiency(t, leg, 1.0) == pytest.approx(1.0, abs=1e-12)
    phi = 0.25 * math.pi * t
    arc = 0.3 * np.column_stack([np.cos(phi), np.sin(phi)])
    chord, length = 0.3 * math.sqrt(2.0), 0.3 * math.pi / 2.0
    assert path_efficiency(t, arc, 2.0) == pytest.approx(chord / length, rel=1e-6)
    assert math.isnan(path_efficiency(t, np.zeros_like(line), 2.0))


def test_overshoot_along_the_target_direction() -> None:
    """Past the target along its direction, in % of its distance; sideways motion is none."""
    target = (0.3 * math.cos(1.0), 0.3 * math.sin(1.0))
    d = np.array([math.cos(1.0), math.sin(1.0)])
    s = np.linspace(0.0, 0.33, 100)  # out to 10 % past the target, then back
    u = np.concatenate([s, s[::-1]])[:, None] * d
    assert overshoot(u, target) == pytest.approx(10.0, rel=1e-9)
    side = np.array([-d[1], d[0]])
    assert overshoot(u / 1.1 + 0.2 * side, target) == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ConfigError, match="zero bend"):
        overshoot(u, (0.0, 0.0))


def test_trial_set_cycles_distances_and_sizes() -> None:
    """Every distance meets every size; the targets lie at their distances."""
    dist, size = [0.2, 0.4], [0.05, 0.1, 0.02]
    trials = tac_trials(np.random.default_rng(1), 12, dist, size, dwell=0.3, timeout=3.0)
    pairs = {(round(math.hypot(*t.target), 9), t.tolerance) for t in trials}
    assert pairs == {(d, s) for d in dist for s in size}
    assert all(t.dwell == 0.3 and t.timeout == 3.0 for t in trials)
    with pytest.raises(ConfigError, match="distances"):
        tac_trials(np.random.default_rng(1), 2, [math.radians(50.0)])


def _o(design: str, done: bool, time: float, eff: float, over: float, div: bool) -> TacOutcome:
    return TacOutcome(design, "cc", 0, (0.3, 0.0), 0.05, done, div, time, eff, over, 0.0, 0.0,
                      1.0, ())  # fmt: skip


def test_summary_counts_and_medians() -> None:
    """Completion rate, medians of the completed trials only, diverged count."""
    xs = [_o("a", True, 0.5, 0.9, 2.0, False), _o("a", True, 0.7, 0.8, 4.0, False),
          _o("a", True, 0.6, 1.0, 6.0, False), _o("a", False, math.nan, math.nan, 50.0, True),
          _o("b", False, math.nan, math.nan, 0.0, False)]  # fmt: skip
    a, b = summarise(xs)
    assert (a.design, a.trials, a.completed, a.diverged) == ("a", 4, 3, 1)
    assert a.completion_rate == pytest.approx(75.0)
    assert (a.time, a.path_efficiency, a.overshoot) == pytest.approx((0.6, 0.9, 4.0))
    assert b.completion_rate == 0.0 and math.isnan(b.time)


def test_default_design_completes_a_trial_on_the_twin() -> None:
    """The MuJoCo twin (default imperfections), the rig preset with the hand, the default user:
    the default design reaches and holds a 25-degree target, without ringing."""
    pytest.importorskip("mujoco")
    from softwrist.simulation.mjcf import twin_preset

    trial = tac_trials(np.random.default_rng(23), 2)[1]
    assert math.degrees(math.hypot(*trial.target)) == pytest.approx(25.0)
    task = TacTask("robust", 1, trial, with_payload(WristParams(), True), UserSettings(),
                   twin_preset("default"))  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        o = run_tac_trial(task)
    assert o.plant == "twin" and o.completed and not o.diverged
    assert 0.2 < o.time < trial.timeout - trial.dwell
    assert 0.9 < o.path_efficiency <= 1.0
    assert o.ringing < math.radians(0.5)
    # the path kept for the plots ends near the target
    assert math.dist(o.path[-1], trial.target) < trial.tolerance


def _trial(
    design: str, k: int, user: UserSettings, preview: Preview = "extrapolate", hand: bool = True
) -> TrialScore:
    from softwrist.simulation.controllers import make_controller
    from softwrist.simulation.rig import rig_preset
    from softwrist.simulation.user import run_trial

    trial = tac_trials(np.random.default_rng(23), 12)[k]
    wrist = with_payload(WristParams(), hand)
    rig = rig_preset(trial.seed)
    gamma = math.atan2(trial.target[1], trial.target[0])
    design_ = make_controller(design, wrist, gamma, rig=rig)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, score = run_trial(design_, wrist, rig, trial, preview, math.radians(45.0), user)
    return score


def test_the_papers_static_offset_is_not_ringing() -> None:
    """docs/user.md, Section 5: the paper's design on trial 5 of the draw sits degrees off the
    live reference (its static error on the rig preset, which the user aims out) without
    oscillating about it: completed, not diverged."""
    s = _trial("paper", 5, UserSettings())
    assert s.max_lag > math.radians(2.0)
    assert s.ringing < math.radians(0.5)
    assert s.completed and not s.diverged


def test_pi_travel_rings_in_the_fast_users_loop_not_from_the_preview() -> None:
    """docs/user.md, Section 5: pi-travel with the fast user rings at the hand's mode whether
    the live reference is extrapolated or held (it previews nothing), and not without the
    hand."""
    from softwrist.simulation.user import fast_user

    previews: tuple[Preview, ...] = ("extrapolate", "hold")
    for preview in previews:
        s = _trial("pi-travel", 0, fast_user(), preview)
        assert s.diverged and s.ringing > math.radians(2.0)
    light = _trial("pi-travel", 0, fast_user(), hand=False)
    assert light.completed and not light.diverged and light.ringing < math.radians(1.0)
