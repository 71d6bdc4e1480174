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
            "--calib",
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


def _quintic(t: np.ndarray, target: float, move_time: float) -> np.ndarray:
    """The minimum-jerk rest-to-rest move, written out here as the independent truth."""
    s = np.clip(t / move_time, 0.0, 1.0)
    return target * (10 * s**3 - 15 * s**4 + 6 * s**5)


def test_render_sequence_then_track(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    frames = tmp_path / "new" / "frames"  # created, parents too
    argv = ["render", "--motion", "radial", "--target", "30deg", "--move-time", "0.4"]
    argv += ["--duration", "0.5", "--fps", "20", "--blur", "0.7", "--noise", "2"]
    code, err = _main([*argv, "--seed", "3", "--out", str(frames)], capsys)
    assert code == 0 and "11 frames" in err
    names = [f"frame_{k:05d}.png" for k in range(11)]
    assert sorted(p.name for p in frames.iterdir()) == [*names, "poses.csv"]
    truth = list(csv.DictReader((frames / "poses.csv").open()))
    assert list(truth[0]) == ["frame", "t", "alpha", "gamma", "source"]
    t = np.array([float(r["t"]) for r in truth])
    alpha = np.array([float(r["alpha"]) for r in truth])
    np.testing.assert_allclose(t, np.arange(11) / 20, atol=1e-12)
    np.testing.assert_allclose(alpha, _quintic(t, np.radians(30), 0.4), atol=1e-10)
    np.testing.assert_allclose([float(r["gamma"]) for r in truth], np.pi, atol=1e-10)
    assert [r["source"] for r in truth] == names

    out = tmp_path / "tracked.csv"
    code, err = _main(["track", "--source", str(frames), "--fps", "20", "--out", str(out)], capsys)
    assert code == 0 and "11 frames, 11 valid" in err
    rows = list(csv.DictReader(out.open()))
    assert [r["source"] for r in rows] == names
    np.testing.assert_allclose([float(r["t"]) for r in rows], t, atol=1e-9)
    tracked = np.array([float(r["alpha"]) for r in rows])
    assert np.median(np.abs(tracked - alpha)) < 2e-3
    assert np.max(np.abs(tracked - alpha)) < 5e-3
    bent = alpha > np.radians(10)
    gamma = np.array([float(r["gamma"]) for r in rows])[bent]
    assert np.all(np.abs(np.angle(np.exp(1j * (gamma - np.pi)))) < 1e-2)


def test_render_sequence_frames_differ_by_seed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """One generator for the sequence: each frame has its own noise, the same for one seed."""
    argv = ["render", "--motion", "ulnar", "--target", "0", "--duration", "0.1", "--fps", "20"]
    for name, seed in (("a", "1"), ("b", "1"), ("c", "2")):
        argv_k = [*argv, "--noise", "3", "--seed", seed, "--out", str(tmp_path / name)]
        assert _main(argv_k, capsys)[0] == 0
    png = [[(tmp_path / d / f"frame_{k:05d}.png").read_bytes() for k in range(3)] for d in "abc"]
    assert png[0] == png[1] and png[0][0] != png[2][0]
    assert len(set(png[0])) == 3  # a still wrist, but fresh noise in every frame


@pytest.mark.parametrize(
    ("extra", "fragment"),
    [
        (["--motion", "ulnar", "--alpha", "0.3"], "not both"),
        ([], "--motion"),
        (["--alpha", "0.3"], "--gamma"),
        (["--alpha", "0.3", "--gamma", "0", "--fps", "10"], "--fps needs --motion"),
        (["--motion", "ulnar", "--duration", "3600", "--fps", "1000"], "3600001 frames"),
    ],
)
def test_render_mode_errors(
    extra: list[str], fragment: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, err = _main(["render", *extra, "--out", str(tmp_path / "out")], capsys)
    assert code == 2 and err.count("\n") == 1 and fragment in err
    assert not list(tmp_path.iterdir())


def test_render_sequence_keeps_an_earlier_sequence(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["render", "--motion", "flexion", "--duration", "0", "--out", str(tmp_path / "seq")]
    assert _main(argv, capsys)[0] == 0
    before = (tmp_path / "seq" / "poses.csv").read_bytes()
    code, err = _main(argv, capsys)
    assert code == 2 and err.count("\n") == 1 and "frame_00000.png" in err
    assert (tmp_path / "seq" / "poses.csv").read_bytes() == before
    code, err = _main([*argv[:-1], str(tmp_path / "seq" / "poses.csv" / "x")], capsys)
    assert code == 2 and err.count("\n") == 1 and "is a file" in err
