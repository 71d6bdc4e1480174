"""The ``[tac]`` kind of campaign study: its run count (trials), its runs and ids, its user
parameters and the checks of its values, without running a trial."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import pytest

from softwrist.campaign.checks import check_values
from softwrist.campaign.runs import tac_wrists
from softwrist.campaign.sampling import iter_runs
from softwrist.campaign.spec import MAX_RUNS, CampaignSpec, parse_spec
from softwrist.campaign.tac_spec import USER_PARAMETERS, user_settings
from softwrist.errors import ConfigError
from softwrist.io.config import read_toml
from softwrist.simulation.user.user import fast_user


def spec_of(text: str) -> CampaignSpec:
    return parse_spec(tomllib.loads(text), Path("."), text)


def test_runs_are_cells_x_plants_x_trials_x_designs() -> None:
    s = spec_of('designs = ["robust", "paper"]\n[tac]\ntrials = 3\nplants = ["cc", "twin"]\n'
                "[grid]\nuser_delay = [0.0, 0.1]\nkb = [0.4, 0.5, 0.6]\n")  # fmt: skip
    assert s.n_runs == 2 * 3 * 2 * 3 * 2
    runs = list(iter_runs(s))
    assert len(runs) == s.n_runs == len({r.run_id for r in runs})
    assert [r.index for r in runs] == list(range(s.n_runs))
    # the same targets in every cell, plant and design
    by_trial: dict[int, set] = {}
    for r in runs:
        assert r.tac is not None
        by_trial.setdefault(r.tac.index, set()).add(r.tac.trial)
    assert sorted(by_trial) == [0, 1, 2] and all(len(v) == 1 for v in by_trial.values())
    assert {r.tac.plant for r in runs if r.tac} == {"cc", "twin"}


def test_the_run_bound_counts_trials() -> None:
    with pytest.raises(ConfigError, match="runs"):
        spec_of(f'designs = ["robust", "paper"]\n[tac]\ntrials = {MAX_RUNS // 2 + 1}\n')
    assert spec_of(f'designs = ["robust"]\n[tac]\ntrials = {MAX_RUNS}\n').n_runs == MAX_RUNS


def test_user_parameters_set_the_users_fields() -> None:
    assert {"user_gain", "user_smoothing", "user_delay", "user_cv", "user_effort"} <= set(
        USER_PARAMETERS
    )
    u = user_settings("fast", {"user_cv": 0.3, "user_delay": 0.08, "user_effort": 0.5})
    assert (u.emg.cv, u.decoder.delay, u.effort) == (0.3, 0.08, 0.5)
    assert u.decoder.gain == fast_user().decoder.gain  # the rest from the base user
    with pytest.raises(ConfigError, match="decoder.gain"):
        user_settings("default", {"user_gain": 200.0})


def test_wrist_parameters_change_the_plant_only_with_the_hand_on() -> None:
    s = spec_of('designs = ["robust"]\n[tac]\n[grid]\nstiffness_scale = [2.0]\n')
    study = s.studies[0]
    model, plant, user = tac_wrists(study, [("stiffness_scale", 2.0), ("user_reach", 0.2)])
    assert model.payload is not None and plant.payload is not None
    assert plant.stiffness == pytest.approx(2.0 * model.stiffness)
    assert model.stiffness == study.wrist.stiffness and user.reach == 0.2


@pytest.mark.parametrize(
    ("text", "names"),
    [
        ("[grid]\nuser_gain = [1.0, 500.0]", "grid.user_gain = 500"),
        ("[distributions]\nuser_delay = { normal = [0.0, 0.05] }\n[sample]\nn = 16",
         "distributions.user_delay"),
        ("[grid]\nkb = [-0.5]", "grid.kb = -0.5"),
    ],
)  # fmt: skip
def test_values_out_of_range_are_refused_before_running(text: str, names: str) -> None:
    s = spec_of('designs = ["robust"]\n[tac]\ntrials = 2\n' + text + "\n")
    with pytest.raises(ConfigError, match=names.replace("[", r"\[")) as exc:
        check_values(s)
    assert "\n" not in str(exc.value)


def test_a_user_parameter_needs_a_tac_study() -> None:
    with pytest.raises(ConfigError, match="user_gain"):
        spec_of('preset = "ideal"\n[grid]\nuser_gain = [1.0]\n')


def test_targets_in_degrees(tmp_path: Path) -> None:
    p = tmp_path / "s.toml"
    p.write_text("[tac]\ndistances_deg = [10, 40]\nsizes_deg = [3]\n")
    tac = parse_spec(read_toml(p)).studies[0].tac
    assert tac is not None
    assert tac.distances == pytest.approx((math.radians(10), math.radians(40)))
    assert tac.sizes == pytest.approx((math.radians(3),))
