"""The optional ROS 2 bridge: pose and bending published, references received (loopback DDS)."""

from __future__ import annotations

import csv
import math
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from softwrist.hardware.ros_bridge import quaternion_from_matrix
from softwrist.io.rig_log import log_columns
from softwrist.model.kinematics import tip_pose_from_arc


def test_quaternion_matches_the_rotation() -> None:
    r = tip_pose_from_arc(0.6, 0.3, 0.075)[:3, :3]
    x, y, z, w = quaternion_from_matrix(r)
    rebuilt = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip
    assert np.allclose(rebuilt, r, atol=1e-12)


def test_bridge_publishes_and_receives() -> None:
    rclpy = pytest.importorskip("rclpy")
    geo = pytest.importorskip("geometry_msgs.msg")
    std = pytest.importorskip("std_msgs.msg")
    from softwrist.hardware.ros_bridge import RosBridge

    bridge = RosBridge(0.075, "softwrist_test")
    try:
        peer = rclpy.create_node("peer", context=bridge.context)
        poses: list[object] = []
        bends: list[list[float]] = []
        peer.create_subscription(geo.PoseStamped, "/softwrist_test/tip_pose", poses.append, 10)
        peer.create_subscription(
            std.Float64MultiArray,
            "/softwrist_test/bending",
            lambda m: bends.append(list(m.data)),
            10,
        )
        ref = peer.create_publisher(std.Float64, "/softwrist_test/alpha_ref", 10)
        got: dict[str, list[object]] = {"tip_transform": [], "tensions": [], "reference": [],
                                        "error": [], "loop_timing": []}  # fmt: skip
        kinds = {"tip_transform": geo.TransformStamped, "tensions": std.Float64MultiArray,
                 "reference": std.Float64, "error": std.Float64,
                 "loop_timing": std.Float64MultiArray}  # fmt: skip
        for name, kind in kinds.items():
            peer.create_subscription(kind, f"/softwrist_test/{name}", got[name].append, 10)
        bridge.executor.add_node(peer)
        labels = (1, 2, 5, 4)
        row = dict.fromkeys(log_columns(labels), math.nan)  # one cycle's log row
        row.update(alpha_ref=0.3, alpha_est=0.28, F1=1.0, F2=2.0, F4=4.0, F5=5.0, jitter_us=12.0,
                   compute_us=340.0, event="")  # fmt: skip
        deadline = time.monotonic() + 10.0
        while (not poses or bridge.alpha_ref is None or not all(got.values())) and (
            time.monotonic() < deadline
        ):
            bridge.publish(0.5, 0.0)
            bridge.publish_row(row)
            ref.publish(std.Float64(data=0.25))
            for _ in range(4):
                bridge.spin_once(0.01)
        assert bridge.alpha_ref == 0.25
        assert bends and bends[-1] == [0.5, 0.0]
        tip = tip_pose_from_arc(0.5, 0.0, 0.075)[:3, 3]
        p = poses[-1].pose.position  # type: ignore[attr-defined]
        assert math.isclose(p.x, tip[0], abs_tol=1e-12) and math.isclose(p.z, tip[2], abs_tol=1e-12)
        tf = got["tip_transform"][-1]
        assert (tf.header.frame_id, tf.child_frame_id) == ("wrist_base", "wrist_tip")  # type: ignore[attr-defined]
        tr = tf.transform.translation  # type: ignore[attr-defined]
        assert math.isclose(tr.x, tip[0], abs_tol=1e-12) and math.isclose(
            tr.z, tip[2], abs_tol=1e-12
        )
        tens = got["tensions"][-1]
        assert list(tens.data) == [1.0, 2.0, 4.0, 5.0]  # type: ignore[attr-defined]
        assert tens.layout.dim[0].label == "F1,F2,F4,F5"  # type: ignore[attr-defined]
        assert got["reference"][-1].data == 0.3  # type: ignore[attr-defined]
        assert math.isclose(got["error"][-1].data, 0.3 - 0.28)  # type: ignore[attr-defined]
        timing = list(got["loop_timing"][-1].data)  # type: ignore[attr-defined]
        assert timing[:2] == [12.0, 340.0] and math.isnan(timing[2])
        bridge.executor.remove_node(peer)
        peer.destroy_node()
    finally:
        bridge.close()


def test_softwrist_run_with_ros_moves_to_a_published_reference(tmp_path: Path) -> None:
    """``softwrist run --virtual --ros``: a peer's alpha_ref starts a move; bending is published."""
    rclpy = pytest.importorskip("rclpy")
    std = pytest.importorskip("std_msgs.msg")
    from softwrist.cli.main import main

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    peer = rclpy.create_node("peer_run", context=ctx)
    bends: list[list[float]] = []
    peer.create_subscription(
        std.Float64MultiArray, "/softwrist_run/bending", lambda m: bends.append(list(m.data)), 10
    )
    errors: list[float] = []
    tensions: list[list[float]] = []
    peer.create_subscription(std.Float64, "/softwrist_run/error", lambda m: errors.append(m.data),
                             10)  # fmt: skip
    peer.create_subscription(std.Float64MultiArray, "/softwrist_run/tensions",
                             lambda m: tensions.append(list(m.data)), 10)  # fmt: skip
    ref = peer.create_publisher(std.Float64, "/softwrist_run/alpha_ref", 10)
    executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
    executor.add_node(peer)
    stop = threading.Event()

    def talk() -> None:  # until the run answers with bending near the reference
        while not stop.is_set():
            ref.publish(std.Float64(data=0.3))
            executor.spin_once(timeout_sec=0.05)

    talker = threading.Thread(target=talk, daemon=True)
    talker.start()
    log = tmp_path / "run.csv"
    try:
        # 50 Hz: the bridge's executor and this peer share the process (and its GIL) with the
        # loop; at 100 Hz the loop missed 32-59 % of its deadlines beside them and the wrist
        # swung by +-0.3 rad in 1 of 3 runs; at 50 Hz 2-4 % (the test is of the bridge)
        status = main(["run", "--virtual", "--target", "0", "--duration", "6", "--rate", "50", "--ros",
                       "softwrist_run", "--log", str(log)])  # fmt: skip
    finally:
        stop.set()
        talker.join(timeout=5.0)
        executor.shutdown()
        peer.destroy_node()
        rclpy.shutdown(context=ctx)
    assert status == 0
    with log.open(newline="") as fh:
        data = list(csv.DictReader(fh))  # plain CSV, the header row first
    # a row's event field joins the cycle's events with "; " (the shaper's note may share it)
    retargets = [r for r in data
                 if any(e.startswith("retarget 0.300000") for e in r["event"].split("; "))]  # fmt: skip
    assert len(retargets) == 1, "one move for a setpoint published every 50 ms"
    t_move = float(retargets[0]["t"])
    assert t_move < 4.0  # discovery took less than the run
    running = [r for r in data if not int(float(r["flags"])) & 16]  # before the safe stop
    assert abs(float(running[-1]["alpha"]) - 0.3) < 0.02
    assert len(bends) > 10 and any(abs(b[0] - 0.3) < 0.03 for b in bends)
    # every cycle's row went out: the error settles as the log's does, tensions by tendon number
    assert len(errors) > 100 and abs(errors[-1]) < 0.02
    logged = [[float(r[f"F{k}"]) for k in (1, 2, 4, 5)] for r in running]
    assert tensions and all(len(f) == 4 for f in tensions)
    assert any(np.allclose(tensions[-1], f, rtol=1e-8) for f in logged)  # a logged cycle's


def test_a_ros_topic_drives_the_virtual_rig_through_a_tac_trial(tmp_path: Path) -> None:
    """A simulated myoelectric user publishes its velocity commands on NODE/live_velocity
    (geometry_msgs/Vector3Stamped) at its decoder's rate, seeing the newest tracked pose; the
    bridge hands them to the loop's live path and the trial, scored by score_trial, reaches
    its target. The loop's clock waits until the bridge has each message (a clock the test
    controls: DDS delivery in wall time does not decide the outcome)."""
    rclpy = pytest.importorskip("rclpy")
    geo = pytest.importorskip("geometry_msgs.msg")
    from live_rig import GatedClock, live_run

    from softwrist.control.live_command import LiveCommands
    from softwrist.hardware.live_sources import LiveDrive
    from softwrist.hardware.loop import RigLoop
    from softwrist.hardware.ros_bridge import RosBridge
    from softwrist.simulation.user import MyoelectricUser, TargetTrial, UserSettings, score_trial

    r, phi = math.radians(25.0), math.radians(-40.0)
    trial = TargetTrial((r * math.cos(phi), r * math.sin(phi)), timeout=4.0)
    bridge = RosBridge(0.075, "softwrist_live")
    peer = rclpy.create_node("emg_front_end", context=bridge.context)
    pub = peer.create_publisher(geo.Vector3Stamped, "/softwrist_live/live_velocity", 10)
    user = MyoelectricUser(UserSettings(), np.random.default_rng(5))
    user.aim(trial.target)
    state: dict[str, object] = {"loop": None, "next": 0.0}
    sent: list[tuple[float, float, float]] = []

    def publish(w: np.ndarray) -> None:
        msg = geo.Vector3Stamped()
        msg.vector.x, msg.vector.y = float(w[0]), float(w[1])
        pub.publish(msg)

    def wait_for(count: int, seconds: float) -> bool:
        deadline = time.monotonic() + seconds
        while bridge.live_received < count and time.monotonic() < deadline:
            bridge.spin_once(0.005)
        return bridge.live_received >= count

    # discovery: a zero command until one arrives, then whatever is still in flight drains
    deadline = time.monotonic() + 20.0
    while not wait_for(1, 0.05):
        assert time.monotonic() < deadline, "no discovery in 20 s"
        publish(np.zeros(2))
    wait_for(10**9, 0.3)
    base = bridge.live_received

    def gate(t: float) -> None:
        loop = state["loop"]
        while float(state["next"]) <= t + 1e-9:  # type: ignore[arg-type]
            track = loop.last_track if isinstance(loop, RigLoop) else None
            seen = (np.zeros(2) if track is None else
                    track.alpha * np.array([math.cos(track.gamma), math.sin(track.gamma)]))  # fmt: skip
            w = user.step(float(state["next"]), seen)  # type: ignore[arg-type]
            publish(w)
            sent.append((t, float(w[0]), float(w[1])))
            state["next"] = float(state["next"]) + user.period  # type: ignore[arg-type]
        assert wait_for(base + len(sent), 20.0), "the bridge lost a live command"

    def before(loop: RigLoop) -> None:
        state["loop"] = loop
        bridge.attach(loop)

    drive = LiveDrive(LiveCommands(math.pi / 4 - 0.03))
    try:
        outcome, result, _ = live_run(tmp_path, drive, trial.timeout, GatedClock(gate),
                                      before=before)  # fmt: skip
    finally:
        peer.destroy_node()
        bridge.close()
    assert outcome.completed, outcome.reason
    assert bridge.live_received == base + len(sent)
    score = score_trial(result, trial)
    assert score.completed and not score.diverged, score
    # the path the loop followed: the integral of the published rates, each from its cycle
    truth = LiveCommands(math.pi / 4 - 0.03)
    for t, wx, wy in sent:
        truth.velocity(t, (wx, wy))
    assert np.allclose(result.u_ref, truth(result.t)[0], rtol=0, atol=1e-12)


def test_softwrist_run_live_ros_moves_to_a_published_target_pose(tmp_path: Path) -> None:
    """``softwrist run --virtual --live ros``: a peer's NODE/live_pose (a target off the
    loop's plane) is approached and held; the log's alpha_ref is its in-plane value."""
    rclpy = pytest.importorskip("rclpy")
    geo = pytest.importorskip("geometry_msgs.msg")
    from softwrist.cli.main import main

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    peer = rclpy.create_node("peer_live", context=ctx)
    pose = peer.create_publisher(geo.Vector3Stamped, "/softwrist_live_run/live_pose", 10)
    stop = threading.Event()

    def talk() -> None:  # a front-end that repeats its target every 50 ms
        msg = geo.Vector3Stamped()
        msg.vector.x, msg.vector.y = 0.25, 0.1
        while not stop.is_set():
            pose.publish(msg)
            time.sleep(0.05)

    talker = threading.Thread(target=talk, daemon=True)
    talker.start()
    log = tmp_path / "run.csv"
    try:  # 50 Hz beside the peer in one process, as the alpha_ref test above
        status = main(["run", "--virtual", "--duration", "6", "--rate", "50", "--live", "ros",
                       "--ros", "softwrist_live_run", "--log", str(log)])  # fmt: skip
    finally:
        stop.set()
        talker.join(timeout=5.0)
        peer.destroy_node()
        rclpy.shutdown(context=ctx)
    assert status == 0
    with log.open(newline="") as fh:
        data = list(csv.DictReader(fh))
    running = [r for r in data if not int(float(r["flags"])) & 16]  # before the safe stop
    moved = [r for r in running if float(r["alpha_ref"]) > 0.0]
    assert moved and float(moved[0]["t"]) < 4.0  # discovery took less than the run
    assert float(running[-1]["alpha_ref"]) == pytest.approx(0.25, abs=1e-12)
    end = running[-1]
    assert math.hypot(float(end["ux"]) - 0.25, float(end["uy"]) - 0.1) < 0.02
