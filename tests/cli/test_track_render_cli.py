"""``softwrist render`` then ``softwrist track`` through their argparse parsers."""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np
import pytest

from softwrist.cli import render, track
from softwrist.errors import SoftWristError


def _main(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    """What softwrist.cli.main does with a SoftWristError: one line on stderr, exit 2."""
    parser = argparse.ArgumentParser(prog="softwrist")
    sub = parser.add_subparsers(dest="command", required=True)
    track.register(sub)
    render.register(sub)
    args = parser.parse_args(argv)
    try:
        code = int(args.func(args))
    except SoftWristError as exc:
        print(f"softwrist {args.command}: error: {exc}", file=sys.stderr)
        code = 2
    return code, capsys.readouterr().err


def test_render_then_track(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    frames = tmp_path / "frames"
    frames.mkdir()
    truth = [(0.0, 0.0), (10.0, 0.0), (20.0, 90.0), (35.0, 180.0), (25.0, 270.0)]
    for i, (a, g) in enumerate(truth):
        code, _ = _main(
            [
                "render",
                "--alpha",
                f"{a}deg",
                "--gamma",
                f"{g}deg",
                "--blur",
                "0.7",
                "--noise",
                "2",
                "--seed",
                str(i),
                "--out",
                str(frames / f"f{i:03d}.png"),
            ],
            capsys,
        )
        assert code == 0
    out = tmp_path / "poses.csv"
    code, err = _main(["track", "--source", str(frames), "--out", str(out)], capsys)
    assert code == 0 and "5 valid" in err
    rows = list(csv.DictReader(out.open()))
    assert list(rows[0]) == [
        "frame", "t", "detected", "valid", "alpha", "gamma", "reproj_px", "alpha_std",
        "gamma_std", "source",
    ]  # fmt: skip
    for i, (row, (a, g)) in enumerate(zip(rows, truth, strict=True)):
        assert row["detected"] == "1" and row["valid"] == "1" and row["source"] == f"f{i:03d}.png"
        assert abs(float(row["alpha"]) - np.radians(a)) < max(2e-3, 4 * float(row["alpha_std"]))
        assert 0 < float(row["alpha_std"]) < 1.5e-3
        if a > 15:
            assert abs(np.angle(np.exp(1j * (float(row["gamma"]) - np.radians(g))))) < 1e-2
    assert float(rows[1]["t"]) == pytest.approx(1 / 30)


def test_track_missing_source(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, err = _main(
        ["track", "--source", str(tmp_path / "nope"), "--out", str(tmp_path / "p.csv")], capsys
    )
    assert code == 2 and err.count("\n") == 1 and "nope" in err


def test_track_bad_calibration(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cam = tmp_path / "cam.yaml"
    cam.write_text("%YAML:1.0\n---\nimage_width: 640\n")
    (tmp_path / "frames").mkdir()
    code, err = _main(
        [
            "track",
            "--source",
            str(tmp_path / "frames"),
            "--camera",
            str(cam),
            "--out",
            str(tmp_path / "p.csv"),
        ],
        capsys,
    )
    assert code == 2 and err.count("\n") == 1 and "cam.yaml" in err and "camera_matrix" in err


def test_track_marks_occluded_frames(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    frames = tmp_path / "frames"
    frames.mkdir()
    _main(["render", "--alpha", "0.3", "--gamma", "1", "--out", str(frames / "a.png")], capsys)
    _main(
        [
            "render",
            "--alpha",
            "0.3",
            "--gamma",
            "1",
            "--marker-id",
            "7",
            "--out",
            str(frames / "b.png"),
        ],
        capsys,
    )  # a different marker: ours is not seen
    out = tmp_path / "p.csv"
    assert _main(["track", "--source", str(frames), "--out", str(out)], capsys)[0] == 0
    rows = list(csv.DictReader(out.open()))
    assert (rows[0]["valid"], rows[1]["detected"], rows[1]["valid"]) == ("1", "0", "0")
    assert rows[1]["alpha"] == "nan"
