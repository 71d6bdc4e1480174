"""``softwrist identify --fit-length-map`` on logs of the virtual rig with the MuJoCo twin, and
the robust design's travel on the fitted map."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from softwrist.cli.main import main
from softwrist.control.command import Frame
from softwrist.control.paths import LinePath
from softwrist.control.reference import Reference
from softwrist.control.robust import RobustController, RobustSettings
from softwrist.errors import ConfigError
from softwrist.io.config import load_wrist, wrist_from_dict, wrist_to_dict
from softwrist.io.identify import motors_at_rest, read_length_log
from softwrist.model.actuation import move_duration
from softwrist.model.params import TendonParams, WristParams

SLACK = 3e-4  # the twin's tendon slack [m]: the travel that only takes up slack
WRIST = WristParams()


@pytest.fixture(scope="module")
def run_logs(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """Three runs of the virtual rig on the twin (paper-rig, slack SLACK), each a move held to
    the end: ulnar to 20 and 35 deg (two bends in a plane tell the moment arm from the chords),
    flexion to 30 deg."""
    out = tmp_path_factory.mktemp("runs")
    logs = []
    for motion, target in (("ulnar", "20deg"), ("ulnar", "35deg"), ("flexion", "30deg")):
        log = out / f"{motion}-{target}.csv"
        argv = ["run", "--virtual", "--plant", "twin", "--twin", "paper-rig", "--twin-set",
                f"tendon_slack={SLACK}", "--fast", "--duration", "3", "--motion", motion,
                "--target", target, "--log", str(log)]  # fmt: skip
        assert main(argv) == 0
        logs.append(log)
    return logs


@pytest.mark.slow
def test_the_fitted_length_map_is_the_twins(run_logs: list[Path], tmp_path: Path) -> None:
    out = tmp_path / "fitted.toml"
    argv = ["identify", "--log", str(run_logs[0]), "--out", str(out),
            "--fit-length-map", *map(str, run_logs)]  # fmt: skip
    assert main(argv) == 0
    rows = np.array(load_wrist(out).tendons.length_map)
    assert rows.shape == (4, 5)
    # The twin's chain: every tendon is taut at the slack plus its chord path; the moment arm
    # is the holes' radius (rho 1.0003-1.0007 measured on the twin-ideal, docs/twin.md), and in
    # a hinge plane the chords shorten every tendon by l alpha^2 / (8 N^2) (N = 5 gaps).
    np.testing.assert_allclose(rows[:, 4], SLACK, atol=2e-6)
    np.testing.assert_allclose(rows[:, 0], 1.0, atol=3e-3)
    chord = WRIST.length / (8 * 5**2)
    np.testing.assert_allclose(rows[:, 1:3], chord, rtol=0.1)
    assert np.all(rows[:, 3] == 0.0)  # no move out of the hinge planes: kxy not excited


@pytest.mark.slow
def test_the_log_reader_keeps_the_rows_at_rest(run_logs: list[Path]) -> None:
    lg = read_length_log(run_logs[0], WRIST)
    assert lg.tendon_stiffness == 2000.0
    # s = x - F / k_t on those rows is the twin's taut travel: B^T u + chords + slack
    b = WRIST.tendons.radius * np.vstack([np.cos(WRIST.tendons.angles),
                                          np.sin(WRIST.tendons.angles)])  # fmt: skip
    s = lg.travel - lg.tensions / lg.tendon_stiffness
    chords = WRIST.length / (8 * 5**2) * np.sum(lg.u**2, axis=1)
    err = s - (lg.u @ b + chords[:, None] + SLACK)
    # the rows at rest: the pretensioned straight wrist before the move and the 20 deg hold
    # (95-109 rows of 300 in ten runs; the device's report takes a few away, by the link's timing)
    alpha = np.hypot(lg.u[:, 0], lg.u[:, 1])
    assert np.count_nonzero(alpha < 1e-3) > 20
    assert np.count_nonzero(np.abs(alpha - math.radians(20.0)) < 0.01) > 20
    assert np.max(np.abs(err)) < 2e-5  # measured 15 um: the chords against the hinge-plane form


@pytest.mark.slow
def test_the_fit_refuses_bends_of_one_size_in_a_plane(run_logs: list[Path], tmp_path: Path) -> None:
    # Without the 35 deg run the ulnar plane has the straight wrist and one bend: the moment
    # arm and the chords trade off (condition number ~1e3) and the fit would follow the scatter.
    out = tmp_path / "fitted.toml"
    argv = ["identify", "--log", str(run_logs[0]), "--out", str(out),
            "--fit-length-map", str(run_logs[0]), str(run_logs[2])]  # fmt: skip
    assert main(argv) == 2
    assert not out.exists()


def test_the_motors_at_rest_are_replayed_from_the_commands() -> None:
    # One motor, 100 rows of 10 ms: at rest at 0, a 150-microstep move commanded at row 10;
    # the trapezoid (4000 /s, 2e4 /s^2) takes 2 sqrt(150 / 2e4) = 0.173 s, so from row 28 on
    # the motor stands at its target.
    t = np.arange(100) * 0.01
    tgt = np.where(np.arange(100) >= 10, 150.0, 0.0)[:, None]
    arrive = 10 + math.ceil(float(move_duration(150.0, 4000.0, 2e4)) / 0.01)
    assert arrive == 28
    rest = motors_at_rest(t, tgt, tgt, 4000.0, 2e4)  # a device that reports its targets
    expect = np.ones(100, bool)
    expect[0] = False  # nothing is known before the first row
    expect[10:arrive] = False
    np.testing.assert_array_equal(rest, expect)
    # A device that reports another position, or a new command at the row, is not at rest:
    # one more microstep at row 80 takes 2 sqrt(1 / 2e4) = 14 ms, so row 82 is at rest again.
    tgt2 = tgt.copy()
    tgt2[80:] = 151.0
    rep = tgt2.copy()
    rep[60], rep[80] = 149.0, 150.0
    rest = motors_at_rest(t, tgt2, rep, 4000.0, 2e4)
    assert rest[59] and not rest[60] and rest[61]
    assert rest[79] and not rest[80] and not rest[81] and rest[82]


def test_a_simulation_log_has_no_motor_positions(tmp_path: Path) -> None:
    log = tmp_path / "traj.csv"
    log.write_text("t,alpha,gamma,F1,F2,F4,F5\n" + "".join(
        f"{k * 0.01},0.1,0,1,1,1,1\n" for k in range(30)))  # fmt: skip
    with pytest.raises(ConfigError, match="motor_F1_pos"):
        read_length_log(log, WRIST)


def test_the_length_map_round_trips_and_is_checked() -> None:
    rows = tuple((1.01, 3e-4, 3.5e-4, 1e-5, 2e-4) for _ in range(4))
    wrist = replace(WRIST, tendons=replace(WRIST.tendons, length_map=rows))
    assert wrist_from_dict(wrist_to_dict(wrist)) == wrist
    assert "length_map" not in wrist_to_dict(WRIST)["tendons"]
    with pytest.raises(ConfigError, match="one per tendon"):
        TendonParams(length_map=rows[:3])
    with pytest.raises(ConfigError, match=r"length_map\[0\]"):
        TendonParams(length_map=((1.0, 0.0, 0.0), *rows[1:]))
    with pytest.raises(ConfigError, match=r"length_map\[2\]\[0\]"):
        TendonParams(length_map=(*rows[:2], (5.0, 0, 0, 0, 0), *rows[3:]))


def test_the_robust_travel_takes_up_the_mapped_length() -> None:
    # Same plan and tensions; the travel differs by the map's s(u) - B^T u at the plan's bend.
    rows = ((1.02, 4e-4, 3e-4, -1e-4, 2e-4), (0.98, 3e-4, 4e-4, 1e-4, 1e-4),
            (1.0, 3.5e-4, 3.5e-4, 0.0, 3e-4), (1.01, 0.0, 0.0, 0.0, 0.0))  # fmt: skip
    mapped = replace(WRIST, tendons=replace(WRIST.tendons, length_map=rows))
    path = LinePath(Reference(kind="quintic", target=math.radians(35.0), duration=1.3), 0.4)
    settings = RobustSettings(step_size=0.0)
    out = []
    for model in (WRIST, mapped):
        ctrl = RobustController(model, settings)
        ctrl.reset(path)
        for k in range(901):
            cmd = ctrl.update(k * 1e-3, Frame(k * 1e-3, path(np.array([k * 1e-3]))[0][0]))
        out.append((cmd.tensions, cmd.travel, ctrl.plan(0.9)[0]))
    (f0, x0, u), (f1, x1, u1) = out
    np.testing.assert_allclose(u1, u, atol=1e-12)
    np.testing.assert_allclose(f1, f0, atol=1e-12)
    r = np.array(rows)
    cc = WRIST.tendons.radius * (u[0] * np.cos(WRIST.tendons.angles)
                                 + u[1] * np.sin(WRIST.tendons.angles))  # fmt: skip
    s = r[:, 0] * cc + r[:, 1] * u[0] ** 2 + r[:, 2] * u[1] ** 2 + r[:, 3] * u[0] * u[1] + r[:, 4]
    np.testing.assert_allclose(x1 - x0, s - cc, atol=1e-12)
