"""Clocks, the camera-angle estimator, the virtual plant and the rig log (no serial port)."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest

from softwrist.control.angle_estimator import AngleEstimator, EstimatorConfig, inplane_angle
from softwrist.hardware.loop import RealTimeClock, SimulatedClock
from softwrist.hardware.virtual import VirtualPlant
from softwrist.io import rig_log
from softwrist.io.config import load_wrist
from softwrist.io.rig_log import RigLogWriter, log_columns, read_rig_log
from softwrist.io.run_stats import TimingStats
from softwrist.model.actuation import StepperConfig, TendonSpringConfig
from softwrist.model.dynamics import actuation_matrix
from softwrist.simulation.metrics import compute_metrics


def test_simulated_clock_jumps_to_deadlines() -> None:
    clock = SimulatedClock()
    clock.sleep_until(0.25)
    clock.sleep_until(0.1)
    assert clock.now() == 0.25 and not clock.realtime


def test_real_time_clock_sleeps_until_the_deadline() -> None:
    clock = RealTimeClock()
    clock.sleep_until(0.02)
    assert 0.02 <= clock.now() < 0.5


def test_estimator_follows_a_ramp_and_holds_when_the_marker_is_lost() -> None:
    est = AngleEstimator(EstimatorConfig(coast_s=0.07))
    rng = np.random.default_rng(0)
    for k in range(60):  # 30 Hz frames of alpha = 0.5 t
        t = k / 30
        est.update(t, 0.5 * t + rng.normal(0, 1e-3))
    now = est.predict(59 / 30)
    assert abs(now.alpha - 0.5 * 59 / 30) < 0.01 and abs(now.alpha_dot - 0.5) < 0.1
    coast = est.predict(59 / 30 + 0.05)
    assert not coast.holding and coast.alpha > now.alpha
    held = [est.predict(59 / 30 + dt) for dt in (0.2, 1.0)]
    assert all(h.holding and h.alpha_dot == 0.0 for h in held)
    assert held[0].alpha == held[1].alpha
    est.update(5.0, math.nan)
    assert est.rejected == 1


def test_inplane_angle_projects_on_the_plane() -> None:
    assert math.isclose(inplane_angle(0.4, math.pi, 0.0), -0.4)
    assert math.isclose(inplane_angle(0.4, 0.0, 0.0), 0.4)


def test_virtual_plant_settles_where_tendon_and_backbone_balance() -> None:
    p = load_wrist()
    stepper, spring = StepperConfig(), TendonSpringConfig()
    plant = VirtualPlant(p, stepper, spring)
    plant.command(None, True)
    plant.command([0, 0, 300, 300], True)  # pull the two ulnar tendons (5 and 4)
    plant.advance_to(1.5)
    f = plant.tensions()
    q_alpha = float(actuation_matrix(p)[0] @ f)  # the plant is compiled: the model's B
    assert plant.x[0] > 0.05 and abs(plant.x[1]) < 1e-9
    assert math.isclose(q_alpha, p.stiffness * plant.x[0], rel_tol=0.02)  # statics: Q = kb u
    assert np.allclose(plant.motor_pos, [0, 0, 300, 300])
    plant.command(None, False)
    assert np.all(plant.tensions() == 0.0)


def test_timing_stats_count_deadline_misses() -> None:
    starts = np.arange(5) * 0.01
    stats = TimingStats.from_cycles(
        starts, [0, 0, 0.002, 0, 0], [0.001, 0.011, 0.009, 0.001, 0.001], 0.01
    )
    assert stats.deadline_misses == 2 and stats.cycles == 5
    table = stats.table()
    assert "deadline misses: 2 of 5" in table and "jitter" in table


def test_rig_log_round_trip_to_a_sim_result(tmp_path: Path) -> None:
    labels = (1, 2, 5, 4)
    cols = log_columns(labels)
    path = tmp_path / "log.csv"
    log = RigLogWriter(path, labels, {"gamma": 0.0, "motion_start": 0.0})
    for k in range(11):
        row = dict.fromkeys(cols, 0.0)
        t = k * 0.01
        row.update(t=t, alpha_ref=0.1, alpha=0.1 - 0.01 * (k < 5), alpha_est=0.1, ux=0.1, uy=0.0,
                   flags=rig_log.FLAG_OUTER | (rig_log.FLAG_STOPPING if k == 10 else 0), qp_ok=1,
                   event="")  # fmt: skip
        log.write([row[c] for c in cols])
    log.close()
    with path.open("a") as fh:
        fh.write("0.2,0.1")  # a row cut short by a crash
    res = read_rig_log(path)
    assert res.t.size == 10 and res.tendon_labels == (1, 2, 4, 5)  # the stop row is left out
    assert res.step_t.size == 10
    assert math.isclose(compute_metrics(res).rmse_rad, math.sqrt(5 * 1e-4 / 10))
    assert read_rig_log(path, include_stop=True).t.size == 11


def test_log_is_readable_while_it_is_written(tmp_path: Path) -> None:
    labels = (1, 2, 5, 4)
    log = RigLogWriter(tmp_path / "l.csv", labels, {}, fsync_s=0.0)
    log.write([0.0] * (len(log.columns) - 1) + [""])
    time.sleep(0.001)
    assert (tmp_path / "l.csv").read_text().count("\n") == 2  # header, row; unclosed
    log.close()


def test_writer_rejects_a_missing_directory(tmp_path: Path) -> None:
    with pytest.raises(Exception, match="not found"):
        RigLogWriter(tmp_path / "nope" / "l.csv", (1,), {})
