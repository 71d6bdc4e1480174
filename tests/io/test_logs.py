"""The one log format: plain CSV and a JSON sidecar, the same columns for simulation and rig,
read back by the standard readers and by read_log; the exchange files of a rig run."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from scipy.io import loadmat
from test_export import make_run

from softwrist.cli.main import main
from softwrist.errors import ConfigError
from softwrist.io import identify
from softwrist.io.config import load_wrist
from softwrist.io.logs import (
    read_log,
    read_table,
    sidecar_path,
    trajectory_columns,
    write_trajectory,
)
from softwrist.io.rig_log import FLAG_OUTER, FLAG_STOPPING, RigLogWriter, log_columns

LABELS = (1, 2, 5, 4)  # the default wrist's tendons in its model order
SIM = ["t", "alpha_ref", "alpha_dot_ref", "alpha", "alpha_dot", "gamma", "ux", "uy",
       "alpha_meas", "alpha_est", "v", "F1", "F2", "F4", "F5"]  # fmt: skip


def test_simulation_and_rig_share_their_column_names() -> None:
    assert list(trajectory_columns(LABELS)) == [*SIM, "tip_force", "ux_ref", "uy_ref"]
    rig = list(log_columns(LABELS))
    assert rig[: len(SIM)] == SIM  # the same names first, in the same order
    assert rig[len(SIM) :] == [
        "gamma_meas", "reproj_px", "alpha_dot_est", "Ftrue1", "Ftrue2", "Ftrue4", "Ftrue5",
        "motor_F1_target", "motor_F2_target", "motor_F4_target", "motor_F5_target",
        "motor_F1_pos", "motor_F2_pos", "motor_F4_pos", "motor_F5_pos", "flags", "device_flags",
        "rx_errors", "jitter_us", "compute_us", "solve_us", "qp_ok", "event",
    ]  # fmt: skip


def test_trajectory_round_trips_through_read_log(tmp_path: Path) -> None:
    run = make_run(np.random.default_rng(7))
    path = tmp_path / "trajectory.csv"
    write_trajectory(run, path)
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == [*SIM, "tip_force", "ux_ref", "uy_ref"]
    np.testing.assert_allclose([float(r["F5"]) for r in rows], run.tensions[:, 2], rtol=1e-11)
    back = read_log(path)
    for name in ("t", "alpha", "gamma", "ux", "alpha_ref", "alpha_meas", "v", "tip_force",
                 "ux_ref", "uy_ref"):  # fmt: skip
        np.testing.assert_allclose(getattr(back, name), getattr(run, name), rtol=1e-11)
    np.testing.assert_array_equal(np.isnan(back.alpha_est), np.isnan(run.alpha_est))
    assert back.tendon_labels == (1, 2, 4, 5)
    np.testing.assert_allclose(back.tensions, run.tensions[:, [0, 1, 3, 2]], rtol=1e-11)
    side = json.loads(sidecar_path(path).read_text())
    assert side["source"] == "simulation" and side["columns"]["F4"] == "N"
    assert {"softwrist", "git_revision", "python", "numpy"} <= set(side["provenance"])
    assert (back.motion_start, back.disturbance_start, back.unreachable) == (0.25, 0.4, 3)


def _rig_rows(path: Path, n: int = 30) -> RigLogWriter:
    cols = log_columns(LABELS)
    log = RigLogWriter(path, LABELS, {"gamma": 0.0, "motion_start": 0.1}, fsync_s=0.0)
    for k in range(n):
        row = dict.fromkeys(cols, 0.0)
        row.update(t=k * 0.01, alpha=math.nan, alpha_dot=math.nan, alpha_est=0.01 * k,
                   alpha_dot_est=1.0, ux=math.nan,
                   uy=math.nan, gamma=math.nan, F1=1.0, F2=2.0, F4=4.0, F5=5.0, solve_us=20.0,
                   Ftrue1=math.nan, Ftrue2=math.nan, Ftrue4=math.nan, Ftrue5=math.nan,
                   flags=FLAG_OUTER | (FLAG_STOPPING if k == n - 1 else 0), qp_ok=1,
                   event="stop, then a \"quote\"" if k == n - 1 else "")  # fmt: skip
        log.write([row[c] for c in cols])
    return log


def test_hardware_log_reads_with_the_estimate_and_drops_cut_rows(tmp_path: Path) -> None:
    path = tmp_path / "log.csv"
    log = _rig_rows(path)
    log.close()
    text = path.read_text().splitlines(keepends=True)
    assert text[0].startswith("t,alpha_ref,")  # the header row first, no metadata line
    text.insert(10, "0.095,0.1,0\n")  # a row a full disk cut short, then ended
    path.write_text("".join(text) + "0.31,0.1")  # and one cut by a crash at the end
    table = read_table(path)
    assert table.dropped == 2 and table.columns["t"].size == 30
    assert table.events is not None and table.events[-1] == 'stop, then a "quote"'
    r = read_log(path)  # hardware: NaN truth, so the estimate and the commanded tensions
    assert r.t.size == 29  # the safe-stop row left out
    np.testing.assert_allclose(r.alpha, 0.01 * np.arange(29))
    np.testing.assert_allclose(r.alpha_dot, 1.0)
    np.testing.assert_allclose(r.gamma, 0.0)  # the bending plane of the sidecar
    np.testing.assert_allclose(r.tensions, np.tile([1.0, 2.0, 4.0, 5.0], (29, 1)))
    np.testing.assert_allclose(r.step_solve_time_s, 20e-6)
    assert r.motion_start == 0.1 and np.all(np.isnan(r.tip_force))
    path.write_text(path.read_text().replace("\n0.05,", "\nabc,", 1))
    with pytest.raises(ConfigError, match="not a number"):
        read_log(path)


def test_old_log_with_a_metadata_line_still_reads(tmp_path: Path) -> None:
    """The format before the sidecar: a ``#`` line, model-ordered tendons, numbered motors."""
    head = ("t,alpha_ref,alpha_dot_ref,alpha,alpha_dot,ux,uy,alpha_meas,gamma_meas,reproj_px,"
            "alpha_est,alpha_dot_est,v,F1,F2,F5,F4,Ftrue1,Ftrue2,Ftrue5,Ftrue4,target1,target2,"
            "target3,target4,pos1,pos2,pos3,pos4,flags,device_flags,rx_errors,jitter_us,"
            "compute_us,solve_us,qp_ok,event")  # fmt: skip
    lines = ["# softwrist rig log v1; motion=ulnar; gamma=0.5; motion_start=0.3; "
             "tendon_labels=1,2,5,4", head]  # fmt: skip
    for k in range(5):
        a = 0.1 * k
        lines.append(f"{0.01 * k},0.4,0,{a},0,{a * math.cos(0.5)},{a * math.sin(0.5)},nan,nan,"
                     f"nan,{a},0,0,1,2,5,4,1.5,2.5,5.5,4.5,0,0,0,0,0,0,0,0,8,0,0,1,2,30,1,"
                     + ("safe stop: a, b" if k == 4 else ""))  # fmt: skip
    path = tmp_path / "old.csv"
    path.write_text("\n".join(lines) + "\n")
    r = read_log(path)
    assert r.tendon_labels == (1, 2, 4, 5) and r.motion_start == 0.3
    np.testing.assert_allclose(r.tensions[0], [1.5, 2.5, 4.5, 5.5])  # the plant's, by number
    np.testing.assert_allclose(r.gamma[1:], 0.5)
    assert read_table(path).events == ["", "", "", "", "safe stop: a, b"]


@pytest.fixture(scope="module")
def rig_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``softwrist run --virtual --fast --motion ulnar --format mcap`` (1.5 s) and its log."""
    log = tmp_path_factory.mktemp("rig") / "run.csv"
    argv = ["run", "--virtual", "--fast", "--duration", "1.5", "--motion", "ulnar", "--log",
            str(log), "--format", "mcap"]  # fmt: skip
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(argv) == 0
    return log


def test_rig_log_opens_in_the_standard_readers(rig_run: Path) -> None:
    with rig_run.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    wrist = load_wrist()
    assert list(rows[0]) == list(log_columns(wrist.tendons.labels))
    data = np.genfromtxt(rig_run, delimiter=",", names=True, usecols=range(len(rows[0]) - 1))
    assert data.size == len(rows) and data.dtype.names is not None
    assert data.dtype.names[: len(SIM)] == tuple(SIM)
    np.testing.assert_array_equal(data["alpha_est"], [float(r["alpha_est"]) for r in rows])
    side = json.loads(sidecar_path(rig_run).read_text())
    assert side["source"] == "rig" and side["tendon_labels"] == [1, 2, 4, 5]
    assert side["settings"]["wrist"]["length"] == wrist.length
    assert side["settings"]["loop"]["rate_hz"] == 100.0 and side["provenance"]["python"]
    out = side["outcome"]
    assert out["reason"] == "completed" and out["motors_disabled_confirmed"] is True
    assert side["columns"]["motor_F5_pos"] == "microsteps" and side["columns"]["t"] == "s"


def test_rig_log_names_each_motor_by_the_tendon_it_pulls(rig_run: Path) -> None:
    """Ulnar flexion pulls the tendons at 315 and 45 deg, the paper's 4 and 5: those motors
    reel in and those tendons carry the load; 1 and 2 stay near the pretension."""
    r = read_log(rig_run)
    c = read_table(rig_run).columns
    late = (c["t"] > 1.2) & (c["flags"].astype(int) & FLAG_STOPPING == 0)
    pull = {k: float(np.mean(c[f"Ftrue{k}"][late])) for k in (1, 2, 4, 5)}
    assert min(pull[4], pull[5]) > 2 * max(pull[1], pull[2])
    reel = {k: float(np.mean(c[f"motor_F{k}_pos"][late])) for k in (1, 2, 4, 5)}
    assert min(reel[4], reel[5]) > max(reel[1], reel[2]) + 50
    assert r.alpha[-1] > 0.1  # it did bend


def test_identify_reads_the_rig_log(rig_run: Path) -> None:
    wrist = load_wrist()
    log = identify.read_log(rig_run, wrist)
    r = read_log(rig_run)
    np.testing.assert_array_equal(log.t, r.t)
    order = [r.tendon_labels.index(k) for k in wrist.tendons.labels]  # the wrist's order
    np.testing.assert_array_equal(log.tensions, r.tensions[:, order])


def test_rig_mcap_validates_and_holds_the_loop_timing(rig_run: Path) -> None:
    table = read_table(rig_run)
    with rig_run.with_suffix(".mcap").open("rb") as fh:
        reader = make_reader(fh, validate_crcs=True, decoder_factories=[DecoderFactory()])
        msgs = [(ch.topic, ros) for _, ch, _, ros in reader.iter_decoded_messages()]
        fh.seek(0)
        meta = {m.name: m.metadata for m in make_reader(fh).iter_metadata()}
    timing = [m for topic, m in msgs if topic == "/rig/timing"]
    assert len(timing) == table.columns["t"].size  # every cycle, the safe stop's too
    np.testing.assert_allclose([m.jitter_s for m in timing], table.columns["jitter_us"] * 1e-6)
    np.testing.assert_allclose([m.compute_s for m in timing], table.columns["compute_us"] * 1e-6)
    assert [m.flags for m in timing] == table.columns["flags"].astype(int).tolist()
    r = read_log(rig_run)
    tens = [m for topic, m in msgs if topic == "/wrist/tensions"]
    np.testing.assert_allclose([list(m.data) for m in tens], r.tensions)
    side = json.loads(meta["softwrist_log"]["sidecar"])
    assert side["outcome"]["motors_disabled_confirmed"] is True


def test_simulate_writes_a_mat_file(tmp_path: Path) -> None:
    out = tmp_path / "sim"
    argv = ["simulate", "--preset", "ideal", "--duration", "0.5", "--no-plots", "--format", "mat",
            "--out", str(out)]  # fmt: skip
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(argv) == 0
    m = loadmat(str(out / "trajectory.mat"), squeeze_me=True, struct_as_record=False)
    r = read_log(out / "trajectory.csv")
    np.testing.assert_array_equal(m["tensions"].labels, [1, 2, 4, 5])
    np.testing.assert_allclose(m["tensions"].F, r.tensions, rtol=1e-11)
    np.testing.assert_allclose(m["bending"].alpha, r.alpha, rtol=1e-11)


def test_a_hand_written_csv_keeps_its_last_line_without_a_newline(tmp_path: Path) -> None:
    path = tmp_path / "ref.csv"
    path.write_text("t,alpha\n0,0\n1,0.25")  # no sidecar: not a log a crash could have cut
    cols = read_table(path).columns
    assert cols["t"].tolist() == [0.0, 1.0] and cols["alpha"][-1] == 0.25
