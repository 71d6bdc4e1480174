"""A TAC campaign through the command line: two users x one design x two trials on a local
cluster of one worker, checked against the TAC test run directly, its report's cells against
the Parquet rows, and ``--resume`` after a part lost and one cut short by a kill."""

from __future__ import annotations

import json
import math
import statistics
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest
from campaign_helpers import softwrist

from softwrist.campaign.results import read_results
from softwrist.campaign.sampling import iter_runs
from softwrist.campaign.spec import load_spec
from softwrist.io.config import load_wrist
from softwrist.simulation.study import with_payload
from softwrist.simulation.user.decoder import DecoderSettings
from softwrist.simulation.user.tac import TacTask, run_tac_trial, tac_trials
from softwrist.simulation.user.user import UserSettings

#: Two users (decoder gains 1 and 3 rad/s) x the default design x two 20 deg targets.
TAC_SPEC = """\
name = "tac-tiny"
seed = 5
designs = ["robust"]
[tac]
trials = 2
distances_deg = [20]
timeout_s = 3.0
[grid]
user_gain = [1.0, 3.0]
"""
GAINS = (1.0, 3.0)


def _rows(out: Path) -> list[dict[str, Any]]:
    return read_results(out / "runs").to_pylist()


@pytest.fixture(scope="module")
def campaign(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Any]:
    d = tmp_path_factory.mktemp("tac")
    spec_file = d / "tac.toml"
    spec_file.write_text(TAC_SPEC)
    out = d / "camp"
    res = softwrist("campaign", str(spec_file), "--out", str(out), "--workers", "1",
                    "--no-progress")  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert "tac-tiny: 4 runs, 0 already done, 4 written (0 errors" in res.stdout
    return spec_file, out, res


def test_one_row_per_trial_with_the_spec_targets(campaign: tuple[Path, Path, Any]) -> None:
    _, out, _ = campaign
    rows = _rows(out)
    assert len(rows) == 4
    targets = tac_trials(np.random.default_rng(5), 2, [math.radians(20.0)], dwell=0.5,
                         timeout=3.0)  # fmt: skip
    for r in rows:
        assert r["status"] == "ok", r["error"]
        assert (r["design"], r["plant"], r["motion"]) == ("robust", "cc", "tac")
        assert r["param_user_gain"] in GAINS
        t = targets[r["trial"]]
        assert (r["tac_target_ux_rad"], r["tac_target_uy_rad"]) == pytest.approx(t.target)
        assert math.hypot(*t.target) == pytest.approx(math.radians(20.0))
        assert r["camera_seed"] == t.seed
        assert not r["diverged"]
        if r["tac_completed"]:  # the dwell began in time and a path cannot beat a straight line
            assert 0.0 <= r["tac_time_s"] <= 3.0 - 0.5
            assert 0.0 < r["tac_path_efficiency"] <= 1.0
        else:
            assert r["tac_time_s"] is None and r["tac_path_efficiency"] is None
        assert r["tac_overshoot_pct"] >= 0.0
    cells = Counter((r["param_user_gain"], r["trial"]) for r in rows)
    assert cells == Counter({(g, k): 1 for g in GAINS for k in (0, 1)})


def test_a_row_is_the_tac_trial_run_directly(campaign: tuple[Path, Path, Any]) -> None:
    """The fast user's first trial, built by hand from the simulation's API (the wrist with
    the hand, a decoder of gain 3 rad/s), gives the campaign's row."""
    _, out, _ = campaign
    row = next(r for r in _rows(out) if r["param_user_gain"] == 3.0 and r["trial"] == 0)
    trial = tac_trials(np.random.default_rng(5), 2, [math.radians(20.0)], timeout=3.0)[0]
    user = UserSettings(decoder=DecoderSettings(gain=3.0))
    wrist = with_payload(load_wrist("default"), True)
    o = run_tac_trial(TacTask("robust", 0, trial, wrist, user))
    assert row["tac_completed"] == o.completed and row["diverged"] == o.diverged
    assert row["tac_overshoot_pct"] == pytest.approx(o.overshoot, rel=1e-9)
    if o.completed:
        assert row["tac_time_s"] == pytest.approx(o.time, rel=1e-9)
        assert row["tac_path_efficiency"] == pytest.approx(o.path_efficiency, rel=1e-9)


def test_report_gives_each_cells_completion_rate_and_median_time(
    campaign: tuple[Path, Path, Any],
) -> None:
    _, out, _ = campaign
    rows = _rows(out)
    res = softwrist("campaign", "report", str(out))
    assert res.returncode == 0, res.stderr
    md = (out / "report.md").read_text()
    assert "## TAC cells" in md
    lines = [x for x in md.splitlines() if x.startswith("| cc | robust |")]
    assert len(lines) == 2
    for gain, line in zip(GAINS, lines, strict=True):
        mine = [r for r in rows if r["param_user_gain"] == gain]
        done = [r["tac_time_s"] for r in mine if r["tac_completed"]]
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert cells[2] == f"{gain:.4g}" and cells[3] == "2"
        assert cells[4] == f"{100 * len(done) / 2:.0f} %"
        assert cells[5] == (f"{statistics.median(done):.3g}" if done else "-")


def test_resume_after_a_killed_part_runs_only_the_lost_trials(
    campaign: tuple[Path, Path, Any],
) -> None:
    spec_file, out, _ = campaign
    before = {r["run_id"]: r for r in _rows(out)}
    parts = sorted((out / "runs").glob("part-*.parquet"))
    lost = [pq.read_table(p).column("run_id").to_pylist() for p in parts[-2:]]
    parts[-1].unlink()  # the kill came before this part was written ...
    data = parts[-2].read_bytes()
    parts[-2].write_bytes(data[: len(data) // 2])  # ... or while it was
    (out / "runs" / ".part-00000000000000000000-deadbeef.tmp").write_bytes(data[:100])
    n_lost = len(lost[0]) + len(lost[1])
    res = softwrist("campaign", str(spec_file), "--out", str(out), "--resume", "--workers",
                    "1", "--no-progress")  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert f"4 runs, {4 - n_lost} already done, {n_lost} written (0 errors" in res.stdout
    after = {r["run_id"]: r for r in _rows(out)}
    spec = load_spec(spec_file)
    assert set(after) == {r.run_id for r in iter_runs(spec)} == set(before)
    timed = ("wall_time_s", "cpu_time_s", "versions")
    for rid, r in after.items():  # a trial's row does not depend on the run that wrote it
        assert {k: v for k, v in r.items() if k not in timed} == {
            k: v for k, v in before[rid].items() if k not in timed
        }


def test_only_reruns_one_trial_and_prints_its_row(
    campaign: tuple[Path, Path, Any], tmp_path: Path
) -> None:
    spec_file, out, _ = campaign
    row = next(r for r in _rows(out) if r["param_user_gain"] == 1.0 and r["trial"] == 1)
    res = softwrist("campaign", str(spec_file), f"--only={row['run_id']}", "--out",
                    str(tmp_path / "one"))  # fmt: skip
    assert res.returncode == (1 if row["diverged"] else 0), res.stderr
    printed = json.loads(res.stdout)
    for key in ("tac_completed", "tac_overshoot_pct", "tac_time_s", "trial", "plant"):
        assert printed.get(key) == row[key]
