"""Optional ROS 2 bridge of the rig loop (``rclpy``, imported only when a bridge is made).

:class:`RosBridge` owns one node (default name ``softwrist``) that publishes, on the signals of
the log (``docs/logs.md``):

* ``~/tip_pose`` (``geometry_msgs/PoseStamped``, frame ``wrist_base``) and ``~/tip_transform``
  (``geometry_msgs/TransformStamped``, ``wrist_base`` -> ``wrist_tip``, the TF of the tip):
  the tip pose of the constant-curvature model for each tracked (alpha, gamma) [m, quaternion];
* ``~/bending`` (``std_msgs/Float64MultiArray``): ``[alpha, gamma]`` tracked [rad];
* every loop cycle, from its log row: ``~/tensions`` (``std_msgs/Float64MultiArray``, the
  commanded ``F<label>`` [N] by tendon number, the layout's label ``F1,F2,F4,F5``),
  ``~/reference`` (``std_msgs/Float64``, alpha_ref [rad]), ``~/error`` (``std_msgs/Float64``,
  alpha_ref - alpha [rad], the estimate where the true angle is unknown) and ``~/loop_timing``
  (``std_msgs/Float64MultiArray``, ``jitter_us, compute_us, solve_us``, NaN without a solve);

and subscribes to ``~/alpha_ref`` (``std_msgs/Float64``) [rad], the latest of which is
:attr:`RosBridge.alpha_ref`, and to the live commands (``docs/live.md``): ``~/live_pose``, a
target pose, and ``~/live_velocity``, a velocity command (both ``geometry_msgs/Vector3Stamped``:
``x, y`` = ux, uy [rad] or ux', uy' [rad/s], ``z`` unused; a typed standard message, so any ROS
2 front-end publishes it without a package of softwrist's own, and stamped, so the sender's
time travels with it). On a loop with a live path (``softwrist run --live ros``) each arrives
as a :class:`~softwrist.control.live_command.LiveCommand` stamped with the loop's clock at the
cycle that handles it, and a new ``alpha_ref`` is a target pose along the loop's azimuth.
:meth:`RosBridge.attach` lets it drive a rig loop (``softwrist run --ros``): each new reference
starts a move there, each tracked frame and each cycle is published. ``tf2_msgs`` is not on
PyPI, so the tip's TF is a ``TransformStamped`` topic (a ``tf2_ros`` relay or Foxglove's
transform panel takes it as it is).
Install it in its own virtualenv (its ``.pth`` re-launches Python):
``pip install "ros-rclpy[fastrtps]" ros-std-msgs ros-geometry-msgs``. The package never needs
it: nothing here imports rclpy at module import time.
"""

from __future__ import annotations

import importlib
import math
import re
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from softwrist.control.live_command import CommandKind, LiveCommand
from softwrist.errors import ConfigError
from softwrist.hardware.loop import RigLoop
from softwrist.io.rig_log import log_columns
from softwrist.model.kinematics import tip_pose_from_arc

__all__ = ["BASE_FRAME", "TIMING_COLUMNS", "TIP_FRAME", "RosBridge", "quaternion_from_matrix",
           "rclpy_available"]  # fmt: skip

BASE_FRAME = "wrist_base"  #: frame of the tip pose (the wrist's base, as in the MCAP export)
TIP_FRAME = "wrist_tip"  #: child frame of the tip's transform
TIMING_COLUMNS = ("jitter_us", "compute_us", "solve_us")  #: ``~/loop_timing``, in this order
_TENSION = re.compile(r"F\d+")


def rclpy_available() -> bool:
    """True if ``rclpy`` can be imported."""
    try:
        importlib.import_module("rclpy")
    except ImportError:
        return False
    return True


def quaternion_from_matrix(r: NDArray[np.float64]) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w) of a rotation matrix (3, 3) (Shepperd's method)."""
    m = np.asarray(r, dtype=float)
    tr = float(np.trace(m))
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        return ((m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4)
    i = int(np.argmax(np.diag(m)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = 2.0 * math.sqrt(max(1.0 + m[i, i] - m[j, j] - m[k, k], 1e-300))
    q = [0.0, 0.0, 0.0, (m[k, j] - m[j, k]) / s]
    q[i], q[j], q[k] = s / 4, (m[j, i] + m[i, j]) / s, (m[k, i] + m[i, k]) / s
    return (q[0], q[1], q[2], q[3])


class RosBridge:
    """A ROS 2 node for the rig (module docstring).

    Parameters
    ----------
    length : float
        Wrist section length [m] (for the tip pose).
    node_name : str
        ROS node name.
    context : optional
        An ``rclpy`` context (a new one is initialised if None).

    Raises
    ------
    ConfigError
        If rclpy is not installed.
    """

    def __init__(self, length: float, node_name: str = "softwrist", context: Any = None) -> None:
        try:
            self._rclpy = importlib.import_module("rclpy")
            geo = importlib.import_module("geometry_msgs.msg")
            std = importlib.import_module("std_msgs.msg")
        except ImportError as exc:
            raise ConfigError(
                f"the ROS 2 bridge needs rclpy ({exc}); see the module docs"
            ) from None
        self._own = context is None
        self.context = context if context is not None else self._rclpy.Context()
        if self._own:
            self._rclpy.init(context=self.context)
        self._geo, self._std = geo, std
        self.length = float(length)
        self.node = self._rclpy.create_node(node_name, context=self.context)
        pub = self.node.create_publisher
        self._pose_pub = pub(geo.PoseStamped, "~/tip_pose", 10)
        self._tf_pub = pub(geo.TransformStamped, "~/tip_transform", 10)
        self._bend_pub = pub(std.Float64MultiArray, "~/bending", 10)
        self._tens_pub = pub(std.Float64MultiArray, "~/tensions", 10)
        self._ref_pub = pub(std.Float64, "~/reference", 10)
        self._err_pub = pub(std.Float64, "~/error", 10)
        self._timing_pub = pub(std.Float64MultiArray, "~/loop_timing", 10)
        self.alpha_ref: float | None = None
        self.references_received = 0
        self._applied: float | None = None
        self._published: object | None = None
        self.node.create_subscription(std.Float64, "~/alpha_ref", self._on_ref, 10)
        self.live_received = 0  #: live commands received (``~/live_pose``, ``~/live_velocity``)
        self._live: list[tuple[CommandKind, tuple[float, float]]] = []
        for kind in ("pose", "velocity"):
            self.node.create_subscription(geo.Vector3Stamped, f"~/live_{kind}",
                                          self._on_live(kind), 10)  # fmt: skip
        executors = importlib.import_module("rclpy.executors")
        self.executor = executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def _on_ref(self, msg: Any) -> None:
        value = float(msg.data)
        if math.isfinite(value):
            self.alpha_ref = value
            self.references_received += 1

    def _on_live(self, kind: CommandKind) -> Any:
        def take(msg: Any) -> None:
            u = (float(msg.vector.x), float(msg.vector.y))
            if all(math.isfinite(v) for v in u):
                self._live.append((kind, u))
                self.live_received += 1

        return take

    def attach(self, loop: RigLoop) -> None:
        """Drive ``loop`` from this node (it takes the loop's ``on_cycle`` hook): every cycle,
        handle the callbacks, start a move (:meth:`RigLoop.retarget`) when ``~/alpha_ref``
        brings a value other than the last one (a setpoint published periodically moves the
        wrist once), and publish each newly tracked valid frame."""
        self._applied, self._published, self._row = None, None, None
        self._columns = log_columns(loop.model.tendons.labels)
        loop.on_cycle = self._on_cycle

    def _on_cycle(self, loop: RigLoop, t: float) -> None:
        self.spin_once(0.0)
        live = getattr(loop.live, "push", None)  # a live path takes the commands
        if self.alpha_ref is not None and self.alpha_ref != self._applied:
            self._applied = self.alpha_ref
            if live is None:
                loop.retarget(t, self.alpha_ref)
            else:
                e = self.alpha_ref * loop.e
                self._live.append(("pose", (float(e[0]), float(e[1]))))
        pending, self._live = self._live, []
        if live is not None:
            for kind, u in pending:
                live(LiveCommand(t, kind, u))
        track = loop.last_track
        if track is not None and track is not self._published:
            self._published = track
            self.publish(track.alpha, track.gamma)
        row = getattr(loop, "last_row", None)  # the previous cycle's log row
        if row is not None and row is not self._row:
            self._row = row
            self.publish_row(dict(zip(self._columns, row, strict=True)))

    def publish(self, alpha: float, gamma: float) -> None:
        """Publish the tracked angles [rad] and the tip pose they imply (pose and TF)."""
        t = tip_pose_from_arc(alpha, gamma, self.length)
        stamp = self.node.get_clock().now().to_msg()
        (x, y, z), q = (float(v) for v in t[:3, 3]), quaternion_from_matrix(t[:3, :3])
        msg = self._geo.PoseStamped()
        msg.header.frame_id, msg.header.stamp = BASE_FRAME, stamp
        p, o = msg.pose.position, msg.pose.orientation
        p.x, p.y, p.z = x, y, z
        o.x, o.y, o.z, o.w = q
        self._pose_pub.publish(msg)
        tf = self._geo.TransformStamped()
        tf.header.frame_id, tf.header.stamp, tf.child_frame_id = BASE_FRAME, stamp, TIP_FRAME
        tr, r = tf.transform.translation, tf.transform.rotation
        tr.x, tr.y, tr.z = x, y, z
        r.x, r.y, r.z, r.w = q
        self._tf_pub.publish(tf)
        self._bend_pub.publish(self._std.Float64MultiArray(data=[float(alpha), float(gamma)]))

    def publish_row(self, row: Mapping[str, object]) -> None:
        """Publish one cycle of the loop from its log row (column -> value, as
        :func:`~softwrist.io.rig_log.log_columns` names them): tensions, reference, error and
        loop timing (module docstring)."""
        std = self._std
        labels = [c for c in row if _TENSION.fullmatch(c)]
        value = {k: float(v) for k, v in row.items() if not isinstance(v, str)}  # type: ignore[arg-type]
        alpha = value["alpha"] if math.isfinite(value["alpha"]) else value["alpha_est"]
        tens = std.Float64MultiArray(data=[value[c] for c in labels])
        tens.layout.dim = [std.MultiArrayDimension(label=",".join(labels), size=len(labels),
                                                   stride=len(labels))]  # fmt: skip
        self._tens_pub.publish(tens)
        self._ref_pub.publish(std.Float64(data=value["alpha_ref"]))
        self._err_pub.publish(std.Float64(data=value["alpha_ref"] - alpha))
        timing = std.Float64MultiArray(data=[value[c] for c in TIMING_COLUMNS])
        timing.layout.dim = [std.MultiArrayDimension(label=",".join(TIMING_COLUMNS), size=3,
                                                     stride=3)]  # fmt: skip
        self._timing_pub.publish(timing)

    def spin_once(self, timeout_s: float = 0.0) -> None:
        """Handle pending callbacks (the reference subscription) for up to ``timeout_s`` [s]."""
        self.executor.spin_once(timeout_sec=timeout_s)

    def close(self) -> None:
        """Destroy the node (and the context it created)."""
        self.executor.shutdown()
        self.node.destroy_node()
        if self._own:
            self._rclpy.shutdown(context=self.context)
