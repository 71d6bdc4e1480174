"""``softwrist run``: a virtual run end to end, and the one-line errors with exit status 2."""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections.abc import Sequence
from pathlib import Path

import pytest

from softwrist.cli import main as cli_main
from softwrist.cli import run as run_cli
from softwrist.errors import SoftWristError

#: A progress line of :class:`softwrist.cli.progress.Progress` without a terminal (printed every
#: 5 s of wall time, so on a loaded machine a short run prints some).
PROGRESS_LINE = re.compile(r"^.+: \S+/\S+ \S+, \d+ s, about (\d+|nan) s left")


def messages(err: str) -> str:
    """``err`` without the progress lines: what a command said about how it ended."""
    return "".join(line for line in err.splitlines(keepends=True) if not PROGRESS_LINE.match(line))


def softwrist(argv: Sequence[str]) -> int:
    """``softwrist`` with the run subcommand (registered locally until main lists it)."""
    if "run" in cli_main.SUBCOMMANDS:
        return cli_main.main(list(argv))
    parser = argparse.ArgumentParser(prog="softwrist")
    run_cli.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(list(argv))
    try:
        return int(args.func(args))
    except SoftWristError as exc:
        print(f"softwrist {args.command}: error: {exc}", file=sys.stderr)
        return 2


def test_virtual_run_writes_log_and_timing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log = tmp_path / "run.csv"
    status = softwrist(["run", "--virtual", "--fast", "--motion", "ulnar", "--duration", "2.5",
                        "--log", str(log)])  # fmt: skip
    captured = capsys.readouterr()
    out = captured.out
    assert status == 0, captured.err + out[-3000:]
    assert "deadline misses" in out and "tracking RMSE" in out
    summary = json.loads(log.with_suffix(".timing.json").read_text())
    assert summary["reason"] == "completed" and summary["cycles"] >= 250
    assert summary["metrics"]["rmse_rad"] < 0.03


@pytest.mark.parametrize("controller", ["robust", "idmpc"])
def test_softer_virtual_wrist_than_the_model(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], controller: str
) -> None:
    """A spring 30 % softer than the model's (issue 5's case) on the virtual rig: the robust
    default tracks within its simulation targets, the paper's ID-MPC does not (true angle)."""
    log = tmp_path / "run.csv"
    status = softwrist(["run", "--virtual", "--fast", "--motion", "flexion", "--duration", "4",
                        "--design", controller, "--plant-set", "kb=0.35",
                        "--log", str(log)])  # fmt: skip
    captured = capsys.readouterr()
    assert status == 0, captured.err + captured.out[-3000:]
    m = json.loads(log.with_suffix(".timing.json").read_text())["metrics"]
    if controller == "robust":
        assert m["rmse_rad"] <= 6e-3 and m["steady_state_error_rad"] <= 2e-3
        assert m["settling_time_s"] is not None and m["settling_time_s"] <= 1.5
    else:
        assert m["rmse_rad"] > 3e-2 or m["steady_state_error_rad"] > 2e-2


def test_bad_calibration_file_exits_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "cam.yaml"
    bad.write_text("%YAML:1.0\n---\nimage_width: 640\n")
    status = softwrist(["run", "--virtual", "--calib", str(bad), "--log", str(tmp_path / "l.csv")])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and "error" in err


def test_unknown_port_exits_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    status = softwrist(
        ["run", "--port", str(tmp_path / "ttyNOPE"), "--log", str(tmp_path / "l.csv")]
    )
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and "cannot open serial port" in err


def test_unknown_controller_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    status = softwrist(["run", "--virtual", "--fast", "--design", "nope", "--duration", "0.1",
                        "--log", str(tmp_path / "l.csv")])  # fmt: skip
    assert status == 2 and "unknown design" in capsys.readouterr().err
