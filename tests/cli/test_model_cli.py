"""``softwrist model`` end to end, in a subprocess as a user runs it."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

EXPECTED_KEYS = [
    "alpha",
    "K1",
    "dK1",
    "K2",
    "K6",
    "dK6",
    "K7",
    "M",
    "C",
    "kb",
    "D",
    "omega_n",
    "M2",
]


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "softwrist.cli.main", *args],
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_json_at_35_degrees_matches_model_md() -> None:
    out = run("model", "--alpha", "0.6108652381980153", "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert list(data) == EXPECTED_KEYS
    # docs/model.md Section 6 golden row for 35 degrees
    assert data["K1"] == pytest.approx(0.147794877621468, rel=1e-12)
    assert data["dK1"] == pytest.approx(-7.16736136632e-3, rel=1e-10)
    assert data["K2"] == pytest.approx(0.0713870808886868, rel=1e-12)
    assert data["K6"] == pytest.approx(2.16479421855e-3, rel=1e-10)
    assert data["dK6"] == pytest.approx(-1.2322408526e-4, rel=1e-9)
    assert data["K7"] == pytest.approx(7.80186419594e-4, rel=1e-10)
    # planar M from its own definition M = ((m1 + 4 m2) l^2 K1 + 3 m2 K3 + 3 m3 K6) / 3
    m = (
        (5e-4 + 4 * 5e-5) * 0.075**2 * data["K1"] + 3 * 5e-5 * 2 * 0.015**2 + 3 * 0.006 * data["K6"]
    ) / 3
    assert data["M"] == pytest.approx(m, rel=1e-12)
    assert data["omega_n"] == pytest.approx(math.sqrt(0.5 / data["M"]), rel=1e-12)
    assert data["D"] == pytest.approx(0.015 / math.sqrt(2), rel=1e-12)
    assert data["M2"][0][0] == pytest.approx(data["M"], rel=1e-12)


def test_table_output_and_help() -> None:
    out = run("model", "--alpha", "0.2", "--gamma", "1.0")
    assert out.returncode == 0 and "omega_n" in out.stdout
    helptext = run("model", "--help").stdout
    assert "35deg" in helptext and "bare: rad" in helptext and "kg m^2" in helptext
    assert "model" in run("--help").stdout


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--wrist", "{bad}", "--alpha", "0.1"], "wrist.length"),
        (["--wrist", "/nonexistent.toml", "--alpha", "0.1"], "no such file"),
        (["--alpha", "nan"], "finite"),
        (["--alpha", "3"], "out of range"),
        (["--wrist", "nosuchpreset", "--alpha", "0.1"], "no such file"),
    ],
)
def test_bad_input_exits_2_with_one_line(tmp_path: Path, args: list[str], fragment: str) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[wrist]\nlength_m = -1.0\n")
    out = run("model", *[a.replace("{bad}", str(bad)) for a in args])
    assert out.returncode == 2
    assert fragment in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1
    assert "Traceback" not in out.stderr
