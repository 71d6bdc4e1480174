"""``softwrist tac`` end to end on a tiny trial set, a user file, and what it refuses.

The command runs through :func:`softwrist.cli.main.main` in-process: exit status 0, the files
it names written, and the trial table's fields within their ranges and consistent with the
summary (recounted from the CSV); bad input is one line and exit 2 with nothing written.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

from softwrist.cli.main import main

TINY = ("tac", "--trials", "2", "--distances", "15", "--timeout", "2.5", "--workers", "1")


def test_tac_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Two designs, two trials each on the CC plant: files written, fields in range, the
    summary's counts equal to the trial table's."""
    out = tmp_path / "tac"
    assert main([*TINY, "--design", "robust", "--design", "pi-travel", "--out", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    assert names == {"trials.csv", "summary.json", "paths-robust-cc.png",
                     "paths-pi-travel-cc.png", "tac-bars.png"}  # fmt: skip
    rows = list(csv.DictReader((out / "trials.csv").open()))
    assert [(r["design"], r["trial"]) for r in rows] == [
        ("robust", "0"),
        ("robust", "1"),
        ("pi-travel", "0"),
        ("pi-travel", "1"),
    ]
    for r in rows:
        target = math.hypot(float(r["target_ux_rad"]), float(r["target_uy_rad"]))
        assert target == pytest.approx(math.radians(15.0), rel=1e-5)
        assert r["completed"] in ("0", "1") and r["diverged"] in ("0", "1")
        if r["completed"] == "1":
            assert 0.0 < float(r["time_s"]) <= 2.5 - 0.5
            assert 0.0 < float(r["path_efficiency"]) <= 1.0
        assert float(r["overshoot_pct"]) >= 0.0
    summary = json.loads((out / "summary.json").read_text())
    for s in summary["designs"]:
        mine = [r for r in rows if r["design"] == s["design"]]
        done = sum(r["completed"] == "1" for r in mine)
        assert (s["trials"], s["completed"]) == (len(mine), done)
        assert s["completion_rate"] == pytest.approx(100.0 * done / len(mine))
        assert s["diverged"] == sum(r["diverged"] == "1" for r in mine)
    robust = summary["designs"][0]
    assert robust["design"] == "robust" and robust["completion_rate"] == 100.0
    assert robust["diverged"] == 0
    text = capsys.readouterr().out
    assert "robust" in text and "pi-travel" in text and "wrote" in text


def test_tac_with_a_user_file(tmp_path: Path) -> None:
    """A TOML user: its fields reach the run (recorded in the summary), the rest default."""
    user = tmp_path / "u.toml"
    user.write_text("effort = 0.5\n[decoder]\ngain = 2.0\n")
    out = tmp_path / "tac"
    argv = [*TINY, "--trials", "1", "--user", str(user), "--out", str(out), "--no-plots"]
    assert main(argv) == 0
    doc = json.loads((out / "summary.json").read_text())
    assert doc["user"]["effort"] == 0.5 and doc["user"]["decoder"]["gain"] == 2.0
    assert doc["user"]["decoder"]["delay"] == 0.05  # the default
    assert {p.name for p in out.iterdir()} == {"trials.csv", "summary.json"}


def test_tac_refuses_a_link_among_its_outputs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """An output file that is a symbolic link: one line, exit 2, the link's target untouched."""
    out = tmp_path / "tac"
    out.mkdir()
    victim = tmp_path / "victim.txt"
    victim.write_text("keep")
    (out / "trials.csv").symlink_to(victim)
    assert main([*TINY, "--out", str(out), "--no-plots"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "symbolic link" in err[0]
    assert victim.read_text() == "keep"


@pytest.mark.parametrize(
    ("extra", "names"),
    [
        (("--design", "nope"), "nope"),
        (("--dwell", "3", "--timeout", "2"), "--timeout"),
        (("--twin", "ideal"), "--plant twin"),
        (("--user", "slow"), "--user"),
    ],
)
def test_tac_bad_input(
    extra: tuple[str, ...], names: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "tac"
    assert main([*TINY, "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and names in err[0]
    assert not out.exists()
