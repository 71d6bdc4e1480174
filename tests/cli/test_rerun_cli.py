"""Outputs that never collide and reproduce themselves: the default folder names, the refusal
of an earlier run's output, the command and settings in every sidecar, and ``softwrist rerun``
giving the same log again (simulate on the constant-curvature wrist and on the twin, and the
virtual rig in simulated time)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from scipy.io import loadmat

from softwrist.cli.main import build_parser, main
from softwrist.cli.simulate import build_case, default_out
from softwrist.control.paths import CirclePath
from softwrist.io.logs import read_table
from softwrist.io.rig_log import wall_clock_columns

SHORT = ["--preset", "rig", "--duration", "1", "--no-plots"]


def _folder(*argv: str) -> str:
    args = build_parser().parse_args(["simulate", *argv])
    return default_out(args, build_case(args)).name


def test_default_folders_differ_in_every_setting_that_changes_the_run() -> None:
    base = ["--motion", "ulnar", "--preset", "rig", "--plant-set", "kb=0.35"]
    assert _folder(*base) == "simulate-ulnar-rig-robust-kb=0.35"  # the README's identify path
    assert _folder(*base, "--plant", "twin", "--twin", "default") == (
        "simulate-ulnar-rig-robust-twin-kb=0.35"
    )
    variants = [
        [],
        ["--plant", "twin"],
        ["--plant", "twin", "--twin", "ideal"],
        ["--plant", "twin", "--twin-set", "friction=0.2"],
        ["--payload"],
        ["--circle"],
        ["--disturbance"],
        ["--gamma", "45deg"],
        ["--seed", "3"],
        ["--backend", "c"],
        ["--design", "paper"],
        ["--duration", "5"],
        ["--move-time", "2"],
        ["--reference", "step"],
        ["--wrist", "config-b"],
        ["--plant-set", "zeta=0.2"],
    ]
    names = [_folder(*base, *v) for v in variants]
    assert len(set(names)) == len(names), names
    assert all(len(n) <= len("simulate-") + 100 for n in names)


def test_an_earlier_runs_folder_is_refused_before_any_work(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "run"
    out.mkdir()
    (out / "trajectory.csv").write_text("earlier\n")
    assert main(["simulate", *SHORT, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "--out" in err and "--overwrite" in err and str(out) in err and "\n" not in err
    assert (out / "trajectory.csv").read_text() == "earlier\n"  # untouched
    assert sorted(p.name for p in out.iterdir()) == ["trajectory.csv"]
    capsys.readouterr()
    (out / "response.png").write_bytes(b"an earlier run's figure")
    (out / "notes.txt").write_text("the user's\n")
    assert main(["simulate", *SHORT, "--out", str(out), "--overwrite"]) == 0  # --no-plots
    assert (out / "trajectory.csv").read_text().startswith("t,alpha_ref")
    assert not (out / "response.png").exists()  # no stale figure beside the new run
    assert (out / "notes.txt").read_text() == "the user's\n"  # not simulate's: kept


def test_simulate_reruns_bit_for_bit_with_its_settings_recorded(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    wrist = tmp_path / "wrist.toml"
    src = Path(__file__).parents[2] / "src/softwrist/presets/default.toml"
    wrist.write_text(src.read_text())
    out = tmp_path / "first"
    argv = ["simulate", *SHORT, "--plant-set", "kb=0.35", "--wrist", str(wrist),
            "--seed", "7", "--format", "mat", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    side = json.loads((out / "trajectory.json").read_text())
    assert side["command"]["argv"] == argv
    assert side["command"]["inputs"]["wrist"]["path"] == str(wrist)
    case = side["settings"]["case"]
    assert case["plant"]["stiffness"] == 0.35 and case["model"]["stiffness"] != 0.35
    assert case["seed"] == 7 and case["rig"]["sensor"]["rate_hz"] == 30.0
    assert side["settings"]["options"]["plant_set"] == ["kb=0.35"]
    meta = loadmat(out / "trajectory.mat", simplify_cells=True)["meta"]
    assert json.loads(meta["sidecar"])["command"]["argv"] == argv

    copy = tmp_path / "copy"
    assert main(["rerun", str(out / "trajectory.json"), "--out", str(copy)]) == 0
    assert (copy / "trajectory.csv").read_bytes() == (out / "trajectory.csv").read_bytes()
    assert main(["rerun", str(out / "trajectory.json"), "--out", str(copy)]) == 2  # exists
    capsys.readouterr()

    older = tmp_path / "older"  # the same run, recorded by another softwrist version
    older.mkdir()
    (older / "trajectory.csv").write_bytes((out / "trajectory.csv").read_bytes())
    side["command"]["softwrist"] = "0.0.1"
    (older / "trajectory.json").write_text(json.dumps(side))
    assert main(["rerun", str(older / "trajectory.json")]) == 0
    assert "softwrist 0.0.1" in capsys.readouterr().err
    assert (tmp_path / "older-rerun" / "trajectory.csv").read_bytes() == (
        out / "trajectory.csv"
    ).read_bytes()

    wrist.write_text(src.read_text() + "\n# edited after the run\n")  # the input changed
    assert main(["rerun", str(out / "trajectory.json"), "--out", str(tmp_path / "c2")]) == 2
    assert not (tmp_path / "c2").exists()


def test_the_twin_reruns_bit_for_bit(tmp_path: Path) -> None:
    out = tmp_path / "twin"
    assert main(["simulate", *SHORT, "--plant", "twin", "--twin-set", "friction=0.2",
                 "--format", "mcap", "--out", str(out)]) == 0  # fmt: skip
    side = json.loads((out / "trajectory.json").read_text())
    assert side["settings"]["case"]["twin"]["friction"] == 0.2
    with (out / "trajectory.mcap").open("rb") as fh:
        meta = {m.name: m.metadata for m in make_reader(fh).iter_metadata()}
    in_mcap = json.loads(meta["softwrist_log"]["sidecar"])
    assert in_mcap["command"] == side["command"] and in_mcap["settings"] == side["settings"]
    assert main(["rerun", str(out / "trajectory.csv")]) == 0  # default: DIR-rerun
    copy = tmp_path / "twin-rerun" / "trajectory.csv"
    assert copy.read_bytes() == (out / "trajectory.csv").read_bytes()


def test_a_virtual_rig_log_reruns_in_every_column_but_wall_clock(tmp_path: Path) -> None:
    log = tmp_path / "run.csv"
    argv = ["run", "--virtual", "--fast", "--duration", "1.5", "--plant-set", "kb=0.35",
            "--log", str(log)]  # fmt: skip
    assert main(argv) == 0
    assert main(argv) == 2  # the log exists: refused
    side = json.loads(log.with_suffix(".json").read_text())
    assert side["command"]["argv"] == argv
    assert side["settings"]["plant_wrist"]["stiffness"] == 0.35
    assert main(["rerun", str(log.with_suffix(".json"))]) == 0
    a, b = read_table(log), read_table(tmp_path / "run-rerun.csv")
    skip = set(wall_clock_columns(list(a.columns)))
    assert {"jitter_us", "compute_us", "solve_us"} <= skip and "alpha" not in skip
    assert list(a.columns) == list(b.columns) and a.events == b.events
    for name, col in a.columns.items():
        if name not in skip:
            np.testing.assert_array_equal(b.columns[name], col, err_msg=name)


def test_rerun_refuses_a_sidecar_without_a_command_or_of_hardware(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    (tmp_path / "trajectory.csv").write_text("t,alpha\n0,0\n")
    (tmp_path / "trajectory.json").write_text('{"format": "softwrist log"}')
    assert main(["rerun", str(tmp_path / "trajectory.json")]) == 2
    assert "no command line" in capsys.readouterr().err
    (tmp_path / "rig.csv").write_text("t,alpha\n0,0\n")
    (tmp_path / "rig.json").write_text(json.dumps({
        "settings": {"virtual": False},
        "command": {"argv": ["run", "--port", "/dev/null", "--log", "rig.csv"], "cwd": "/"},
    }))  # fmt: skip
    assert main(["rerun", str(tmp_path / "rig.json")]) == 2
    assert "hardware" in capsys.readouterr().err


def test_a_circle_logs_its_2d_reference(tmp_path: Path) -> None:
    out = tmp_path / "circle"
    assert main(["simulate", *SHORT[:2], "--circle", "--duration", "3", "--out", str(out)]) == 0
    c = read_table(out / "trajectory.csv").columns
    u_ref = CirclePath()(c["t"])[0]  # the path's own formula, 30 deg at 0.5 Hz from gamma 0
    np.testing.assert_allclose(c["ux_ref"], u_ref[:, 0], atol=1e-11)
    np.testing.assert_allclose(c["uy_ref"], u_ref[:, 1], atol=1e-11)
    np.testing.assert_allclose(np.hypot(c["ux_ref"], c["uy_ref"]), c["alpha_ref"], atol=1e-11)
    assert np.ptp(c["uy_ref"]) > math.radians(40)  # both axes move
    for name in ("response.png", "error.png", "tensions.png"):
        assert (out / name).stat().st_size > 1000


@pytest.mark.parametrize("gamma", [0.0, math.pi / 2])
def test_a_line_logs_its_reference_along_its_azimuth(tmp_path: Path, gamma: float) -> None:
    out = tmp_path / "line"
    assert main(["simulate", "--duration", "0.5", "--no-plots", "--gamma", f"{gamma}",
                 "--out", str(out)]) == 0  # fmt: skip
    c = read_table(out / "trajectory.csv").columns
    np.testing.assert_allclose(c["ux_ref"], c["alpha_ref"] * math.cos(gamma), atol=1e-15)
    np.testing.assert_allclose(c["uy_ref"], c["alpha_ref"] * math.sin(gamma), atol=1e-15)
