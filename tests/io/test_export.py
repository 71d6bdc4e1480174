"""write_run: MCAP (ROS 2) and MATLAB files read back with their own libraries match the run."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from scipy.io import loadmat

from softwrist.errors import ConfigError
from softwrist.io.export import format_for_path, write_run
from softwrist.io.logs import read_trajectory
from softwrist.io.mcap_log import SCHEMAS, TOPICS
from softwrist.model.kinematics import (
    rotation_from_arc,
    tip_pose_from_arc,
    tip_quaternion_from_curvature,
)
from softwrist.simulation.results import SimResult

LENGTH = 0.075


def decoded(path: Path, topics: list[str] | None = None) -> list[tuple[str, int, object]]:
    """(topic, log time [ns], decoded ROS 2 message) of every message, in file order."""
    with path.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        return [
            (ch.topic, msg.log_time, ros)
            for _, ch, msg, ros in reader.iter_decoded_messages(topics=topics)
        ]


def make_run(rng: np.random.Generator, n: int = 400, k: int = 40) -> SimResult:
    """A run with distinct values in every signal (a circle of growing bend, noisy channels)."""
    t = np.arange(n) * 1e-3 + 0.25
    alpha = np.linspace(0.0, 0.7, n)
    gamma = np.linspace(-math.pi, math.pi, n, endpoint=False)
    tensions = rng.uniform(0.0, 30.0, (n, 4))
    return SimResult(
        t=t,
        alpha=alpha,
        alpha_dot=np.gradient(alpha, t),
        gamma=gamma,
        ux=alpha * np.cos(gamma),
        uy=alpha * np.sin(gamma),
        alpha_ref=alpha + rng.normal(0, 1e-3, n),
        alpha_dot_ref=rng.normal(0, 1, n),
        alpha_meas=alpha + rng.normal(0, 1e-3, n),
        alpha_est=np.where(np.arange(n) % 50 == 7, np.nan, alpha),
        v=rng.normal(0, 1, n),
        tensions=tensions,
        tendon_labels=(1, 2, 5, 4),
        tip_force=np.where((t > 0.4) & (t < 0.41), 2.0, 0.0),
        step_t=t[:: n // k][:k],
        step_solve_time_s=rng.uniform(5e-6, 5e-5, k),
        step_slack=rng.uniform(0, 1e-3, k),
        step_iterations=rng.integers(0, 9, k),
        step_ok=rng.uniform(size=k) > 0.1,
        unreachable=3,
        disturbance_start=0.4,
        motion_start=0.25,
        ux_ref=rng.normal(0, 0.3, n),
        uy_ref=rng.normal(0, 0.3, n),
    )


@pytest.fixture
def run() -> SimResult:
    return make_run(np.random.default_rng(20260515))


def same(got: list[float], want: np.ndarray) -> None:
    np.testing.assert_array_equal(np.asarray(got, dtype=float), np.asarray(want, dtype=float))


def test_mcap_summary_counts_every_channel_and_schema(run: SimResult, tmp_path: Path) -> None:
    path = write_run(run, tmp_path / "run.mcap", length=LENGTH)
    with path.open("rb") as fh:
        reader = make_reader(fh)
        header = reader.get_header()
        summary = reader.get_summary()
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert header.profile == "ros2"
    assert summary is not None and summary.statistics is not None
    n, k = run.t.size, run.step_t.size
    assert summary.statistics.message_count == 4 * n + k
    sim_topics = set(TOPICS) - {"/rig/timing"}  # a simulation has no loop timing
    assert summary.statistics.channel_count == len(sim_topics) == 5
    assert summary.statistics.schema_count == len(SCHEMAS) - 1 == 5
    by_topic = {c.topic: c for c in summary.channels.values()}
    assert set(by_topic) == sim_topics
    for topic, ch in by_topic.items():
        assert ch.message_encoding == "cdr"
        schema = summary.schemas[ch.schema_id]
        assert (schema.name, schema.encoding) == (TOPICS[topic], "ros2msg")
        count = summary.statistics.channel_message_counts[ch.id]
        assert count == (k if topic == "/controller/step" else n)
    assert summary.statistics.message_start_time == round(run.t[0] * 1e9)
    assert summary.statistics.message_end_time == round(run.t[-1] * 1e9)
    m = meta["softwrist"]
    assert m["tendon_labels"] == "1,2,4,5" and m["unreachable"] == "3"
    assert float(m["wrist_length_m"]) == LENGTH and float(m["disturbance_start_s"]) == 0.4


def test_mcap_messages_decode_to_the_run(run: SimResult, tmp_path: Path) -> None:
    path = write_run(run, tmp_path / "run.mcap", length=LENGTH)
    got: dict[str, list] = {topic: [] for topic in TOPICS}
    times: dict[str, list[int]] = {topic: [] for topic in TOPICS}
    assert not got["/rig/timing"]
    for topic, log_time, ros in decoded(path):
        got[topic].append(ros)
        times[topic].append(log_time)
    state = got["/wrist/state"]
    for name in ("alpha", "alpha_dot", "gamma", "ux", "uy"):
        same([getattr(s, name) for s in state], getattr(run, name))
    stamps = [s.header.stamp.sec * 10**9 + s.header.stamp.nanosec for s in state]
    assert stamps == [round(x * 1e9) for x in run.t]
    assert times["/wrist/state"] == stamps == times["/wrist/tensions"]
    track = got["/wrist/tracking"]
    for name in ("alpha_ref", "alpha_dot_ref", "alpha_meas", "alpha_est", "v", "tip_force"):
        same([getattr(s, name) for s in track], getattr(run, name))
    same([s.error for s in track], run.alpha_ref - run.alpha)
    same([[s.ux_ref, s.uy_ref] for s in track], np.column_stack([run.ux_ref, run.uy_ref]))
    tens = got["/wrist/tensions"]
    same([list(s.data) for s in tens], run.tensions[:, [0, 1, 3, 2]])  # F1 F2 F4 F5
    assert {(d.label, d.size) for s in tens for d in s.layout.dim} == {("F1,F2,F4,F5", 4)}
    steps = got["/controller/step"]
    assert times["/controller/step"] == [round(x * 1e9) for x in run.step_t]
    same([s.solve_time_s for s in steps], run.step_solve_time_s)
    same([s.slack for s in steps], run.step_slack)
    assert [s.iterations for s in steps] == run.step_iterations.tolist()
    assert [s.ok for s in steps] == run.step_ok.tolist()


def quaternion_matrix(x: float, y: float, z: float, w: float) -> np.ndarray:
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def test_mcap_tip_pose_is_the_forward_kinematics(run: SimResult, tmp_path: Path) -> None:
    path = write_run(run, tmp_path / "run.mcap", length=LENGTH)
    poses = [ros for _, _, ros in decoded(path, ["/wrist/tip_pose"])]
    assert len(poses) == run.t.size
    want = tip_pose_from_arc(run.alpha, run.gamma, LENGTH)
    for k, p in enumerate(poses):
        assert p.header.frame_id == "wrist_base"
        pos = [p.pose.position.x, p.pose.position.y, p.pose.position.z]
        np.testing.assert_allclose(pos, want[k, :3, 3], atol=1e-15)
        q = p.pose.orientation
        assert math.isclose(q.x**2 + q.y**2 + q.z**2 + q.w**2, 1.0, rel_tol=1e-14)
        np.testing.assert_allclose(
            quaternion_matrix(q.x, q.y, q.z, q.w), want[k, :3, :3], atol=1e-14
        )


def test_tip_quaternion_is_the_rotation_matrix_near_and_at_straight() -> None:
    for a, g in [(0.0, 0.0), (1e-9, 2.0), (0.3, -1.0), (math.pi / 2, 3.0)]:
        q = tip_quaternion_from_curvature(a * math.cos(g), a * math.sin(g))
        np.testing.assert_allclose(quaternion_matrix(*q), rotation_from_arc(a, g), atol=1e-15)


def test_mat_file_loads_as_structs_with_units(run: SimResult, tmp_path: Path) -> None:
    path = write_run(run, tmp_path / "run.mat", length=LENGTH)
    m = loadmat(str(path), squeeze_me=True, struct_as_record=False)
    b = m["bending"]
    for name in ("alpha", "alpha_dot", "gamma", "ux", "uy"):
        np.testing.assert_array_equal(getattr(b, name), getattr(run, name))
    np.testing.assert_array_equal(b.t, run.t)
    assert (b.units.alpha, b.units.alpha_dot, b.units.t) == ("rad", "rad/s", "s")
    np.testing.assert_array_equal(m["reference"].alpha_ref, run.alpha_ref)
    np.testing.assert_array_equal(m["reference"].ux_ref, run.ux_ref)
    np.testing.assert_array_equal(m["reference"].uy_ref, run.uy_ref)
    c = m["control"]
    np.testing.assert_array_equal(c.alpha_est, run.alpha_est)  # NaNs survive
    np.testing.assert_array_equal(c.error, run.alpha_ref - run.alpha)
    assert c.units.v == "rad/s^2" and c.units.tip_force == "N"
    tens = m["tensions"]
    assert tens.F.shape == (run.t.size, 4) and tens.units.F == "N"
    np.testing.assert_array_equal(tens.F, run.tensions[:, [0, 1, 3, 2]])
    np.testing.assert_array_equal(tens.labels, [1, 2, 4, 5])
    assert "timing" not in m  # a simulation has no loop timing
    tip = m["tip"]
    want = tip_pose_from_arc(run.alpha, run.gamma, LENGTH)
    np.testing.assert_allclose(tip.position, want[:, :3, 3], atol=1e-15)
    s = m["steps"]
    np.testing.assert_array_equal(s.t, run.step_t)
    np.testing.assert_array_equal(s.iterations, run.step_iterations)
    np.testing.assert_array_equal(s.ok.astype(bool), run.step_ok)
    meta = m["meta"]
    assert meta.wrist_length_m == LENGTH and meta.unreachable == 3
    assert meta.disturbance_start_s == 0.4 and meta.motion_start_s == 0.25


def test_csv_through_write_run_is_the_trajectory(run: SimResult, tmp_path: Path) -> None:
    path = write_run(run, tmp_path / "trajectory.csv", length=LENGTH)
    cols = read_trajectory(path)
    np.testing.assert_allclose(cols["alpha"], run.alpha, rtol=1e-11)
    np.testing.assert_allclose(cols["F5"], run.tensions[:, 2], rtol=1e-11)


def test_bad_targets_are_one_line_config_errors(run: SimResult, tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"unknown log format '\.parquet'"):
        write_run(run, tmp_path / "run.parquet", length=LENGTH)
    with pytest.raises(ConfigError, match="does not exist"):
        write_run(run, tmp_path / "missing" / "run.mcap", length=LENGTH)
    with pytest.raises(ConfigError, match="is a directory"):
        write_run(run, tmp_path, "mat", length=LENGTH)
    with pytest.raises(ConfigError, match="unknown"):
        write_run(run, tmp_path / "run.bin", "hdf5", length=LENGTH)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="length"):
        write_run(run, tmp_path / "run.mat", length=0.0)
    assert not list(tmp_path.iterdir())
    assert format_for_path("A/B.MCAP") == "mcap"
