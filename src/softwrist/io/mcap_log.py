"""A run as an MCAP file with ROS 2 message schemas (Foxglove, PlotJuggler, rosbag2 readers).

The file uses the ``ros2`` profile: every schema is ROS 2 ``.msg`` text (``ros2msg`` encoding,
dependencies appended after ``====`` separator lines, as rosbag2 writes them) and every message
is CDR, so the viewers decode it with no ROS installation and no extra plug-in. Topics, one
message per grid point unless noted (stamps = run time ``t`` + ``start_ns``):

=====================  ==================================  =========================================
topic                  type                                content (SI units)
=====================  ==================================  =========================================
``/wrist/state``       ``softwrist_msgs/msg/Bending``      alpha, alpha_dot, gamma, ux, uy (true)
``/wrist/tracking``    ``softwrist_msgs/msg/Tracking``     reference, measurement, estimate, error,
                                                           commanded acceleration v, tip force,
                                                           reference curvature ux_ref, uy_ref
``/wrist/tip_pose``    ``geometry_msgs/msg/PoseStamped``   tip pose in ``wrist_base`` [m]
``/wrist/tensions``    ``std_msgs/msg/Float64MultiArray``  tendon tensions [N] by tendon number,
                                                           the order the layout's label spells
                                                           (``F1,F2,F4,F5``)
``/controller/step``   ``softwrist_msgs/msg/ControllerStep`` one per outer step: QP solve time [s],
                                                           slack, iterations, ok
``/rig/timing``        ``softwrist_msgs/msg/LoopTiming``   rig logs only, one per loop cycle:
                                                           jitter, compute and solve time [s],
                                                           the cycle's flags
=====================  ==================================  =========================================

A metadata record named ``softwrist`` holds the run's scalars (tendon labels, motion and
disturbance start, unreachable count, wrist length) as strings; one named ``softwrist_log``
holds the log's sidecar (settings, provenance, outcome) as JSON text under ``sidecar``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from mcap.records import Schema
from mcap_ros2.writer import Writer
from numpy.typing import NDArray

from softwrist import __version__
from softwrist.io.logs import tendon_order, tension_columns
from softwrist.io.rig_log import LoopTiming
from softwrist.model.kinematics import tip_position_from_curvature, tip_quaternion_from_curvature
from softwrist.simulation.results import SimResult

__all__ = ["SCHEMAS", "TOPICS", "write_mcap"]

FloatArray = NDArray[np.float64]

_SEP = "=" * 80

_DEPENDENCIES = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec\n",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Quaternion": "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n",
    "geometry_msgs/Pose": "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n",
    "std_msgs/MultiArrayDimension": "string label\nuint32 size\nuint32 stride\n",
    "std_msgs/MultiArrayLayout": "std_msgs/MultiArrayDimension[] dim\nuint32 data_offset\n",
}

_HEADER_DEPS = ("std_msgs/Header", "builtin_interfaces/Time")

#: Schema name -> (its own ``.msg`` text, the dependencies it needs).
_MSGS: dict[str, tuple[str, tuple[str, ...]]] = {
    "softwrist_msgs/msg/Bending": (
        "# Constant-curvature state (docs/model.md Section 1): rad and rad/s.\n"
        "std_msgs/Header header\n"
        "float64 alpha\nfloat64 alpha_dot\nfloat64 gamma\nfloat64 ux\nfloat64 uy\n",
        _HEADER_DEPS,
    ),
    "softwrist_msgs/msg/Tracking": (
        "# Reference, measurement and command: rad, rad/s, rad/s^2; tip_force in N.\n"
        "std_msgs/Header header\n"
        "float64 alpha_ref\nfloat64 alpha_dot_ref\nfloat64 alpha_meas\nfloat64 alpha_est\n"
        "float64 error\nfloat64 v\nfloat64 tip_force\n"
        "# The reference curvature u_ref (a 2-D path such as the circle): rad.\n"
        "float64 ux_ref\nfloat64 uy_ref\n",
        _HEADER_DEPS,
    ),
    "softwrist_msgs/msg/ControllerStep": (
        "# One outer (MPC) step: solve time in s.\n"
        "std_msgs/Header header\n"
        "float64 solve_time_s\nfloat64 slack\nint64 iterations\nbool ok\n",
        _HEADER_DEPS,
    ),
    "geometry_msgs/msg/PoseStamped": (
        "std_msgs/Header header\ngeometry_msgs/Pose pose\n",
        (*_HEADER_DEPS, "geometry_msgs/Pose", "geometry_msgs/Point", "geometry_msgs/Quaternion"),
    ),
    "softwrist_msgs/msg/LoopTiming": (
        "# One rig loop cycle: times in s (solve_time_s NaN without an outer step); flags as\n"
        "# the rig log's (1 frame, 2 valid, 4 hold, 8 outer step, 16 safe stop, 32 unreachable).\n"
        "std_msgs/Header header\n"
        "float64 jitter_s\nfloat64 compute_s\nfloat64 solve_time_s\nuint32 flags\n",
        _HEADER_DEPS,
    ),
    "std_msgs/msg/Float64MultiArray": (
        "std_msgs/MultiArrayLayout layout\nfloat64[] data\n",
        ("std_msgs/MultiArrayLayout", "std_msgs/MultiArrayDimension"),
    ),
}


def _schema_text(name: str) -> str:
    own, deps = _MSGS[name]
    return own + "".join(f"{_SEP}\nMSG: {d}\n{_DEPENDENCIES[d]}" for d in deps)


#: Schema name -> full ``ros2msg`` text, as written to the file.
SCHEMAS: dict[str, str] = {name: _schema_text(name) for name in _MSGS}

#: Topic -> schema name.
TOPICS: dict[str, str] = {
    "/wrist/state": "softwrist_msgs/msg/Bending",
    "/wrist/tracking": "softwrist_msgs/msg/Tracking",
    "/wrist/tip_pose": "geometry_msgs/msg/PoseStamped",
    "/wrist/tensions": "std_msgs/msg/Float64MultiArray",
    "/controller/step": "softwrist_msgs/msg/ControllerStep",
    "/rig/timing": "softwrist_msgs/msg/LoopTiming",
}


def _stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def _header(ns: int, frame: str = "wrist_base") -> dict[str, object]:
    return {"stamp": _stamp(ns), "frame_id": frame}


def _ns(t: FloatArray, start_ns: int) -> list[int]:
    return [start_ns + round(float(x) * 1e9) for x in t]


def write_mcap(
    result: SimResult,
    path: str | Path,
    length: float,
    start_ns: int = 0,
    timing: LoopTiming | None = None,
    sidecar: Mapping[str, Any] | None = None,
) -> None:
    """Write ``result`` as an MCAP file (module docstring).

    Parameters
    ----------
    result : SimResult
        The run (grid arrays of shape (N,), tensions (N, N_t), per-step arrays (K,)).
    path : str or Path
        Output file; its directory must exist.
    length : float
        Backbone length l of the wrist [m], for the tip pose.
    start_ns : int
        Time stamp of t = 0 [ns since the Unix epoch]; 0 keeps run time.
    timing : LoopTiming, optional
        A rig log's loop timing (the ``/rig/timing`` topic; none without it).
    sidecar : mapping, optional
        The log's sidecar, stored as JSON in the ``softwrist_log`` metadata record.
    """
    labels = sorted(result.tendon_labels)
    with Path(path).open("wb") as fh:
        writer = Writer(fh)
        names = [n for n in SCHEMAS if timing is not None or n != TOPICS["/rig/timing"]]
        schemas = {name: writer.register_msgdef(name, SCHEMAS[name]) for name in names}
        _write_grid(writer, schemas, result, length, start_ns)
        for k, ns in enumerate(_ns(result.step_t, start_ns)):
            step = {
                "header": _header(ns),
                "solve_time_s": float(result.step_solve_time_s[k]),
                "slack": float(result.step_slack[k]),
                "iterations": int(result.step_iterations[k]),
                "ok": bool(result.step_ok[k]),
            }
            writer.write_message("/controller/step", schemas[TOPICS["/controller/step"]], step, ns)
        if timing is not None:
            _write_timing(writer, schemas[TOPICS["/rig/timing"]], timing, start_ns)
        writer.add_metadata(
            "softwrist",
            {
                "softwrist_version": __version__,
                "tendon_labels": ",".join(str(k) for k in labels),
                "tensions_unit": "N",
                "wrist_length_m": repr(float(length)),
                "motion_start_s": repr(float(result.motion_start)),
                "disturbance_start_s": repr(result.disturbance_start),
                "unreachable": str(int(result.unreachable)),
            },
        )
        if sidecar is not None:
            text = json.dumps(dict(sidecar), default=str, allow_nan=True)
            writer.add_metadata("softwrist_log", {"sidecar": text})
        writer.finish()


def _write_timing(writer: Writer, schema: Schema, timing: LoopTiming, start_ns: int) -> None:
    for k, ns in enumerate(_ns(timing.t, start_ns)):
        msg = {
            "header": _header(ns),
            "jitter_s": float(timing.jitter_s[k]),
            "compute_s": float(timing.compute_s[k]),
            "solve_time_s": float(timing.solve_s[k]),
            "flags": int(timing.flags[k]),
        }
        writer.write_message("/rig/timing", schema, msg, ns)


def _write_grid(
    writer: Writer, schemas: dict[str, Schema], result: SimResult, length: float, start_ns: int
) -> None:
    """The per-grid-point topics, in time order."""
    pos = tip_position_from_curvature(result.ux, result.uy, length)
    quat = tip_quaternion_from_curvature(result.ux, result.uy)
    err = result.error
    u_ref = result.u_ref
    n_t = result.tensions.shape[1]
    order = tendon_order(result.tendon_labels)
    dims = [{"label": ",".join(tension_columns(result.tendon_labels)), "size": n_t, "stride": n_t}]
    s_state, s_track = schemas[TOPICS["/wrist/state"]], schemas[TOPICS["/wrist/tracking"]]
    s_pose, s_tens = schemas[TOPICS["/wrist/tip_pose"]], schemas[TOPICS["/wrist/tensions"]]
    for k, ns in enumerate(_ns(result.t, start_ns)):
        h = _header(ns)
        state = {
            "header": h,
            "alpha": float(result.alpha[k]),
            "alpha_dot": float(result.alpha_dot[k]),
            "gamma": float(result.gamma[k]),
            "ux": float(result.ux[k]),
            "uy": float(result.uy[k]),
        }
        track = {
            "header": h,
            "alpha_ref": float(result.alpha_ref[k]),
            "alpha_dot_ref": float(result.alpha_dot_ref[k]),
            "alpha_meas": float(result.alpha_meas[k]),
            "alpha_est": float(result.alpha_est[k]),
            "error": float(err[k]),
            "v": float(result.v[k]),
            "tip_force": float(result.tip_force[k]),
            "ux_ref": float(u_ref[k, 0]),
            "uy_ref": float(u_ref[k, 1]),
        }
        x, y, z = (float(c) for c in pos[k])
        qx, qy, qz, qw = (float(c) for c in quat[k])
        pose = {
            "header": h,
            "pose": {
                "position": {"x": x, "y": y, "z": z},
                "orientation": {"x": qx, "y": qy, "z": qz, "w": qw},
            },
        }
        tens = {
            "layout": {"dim": dims, "data_offset": 0},
            "data": [float(result.tensions[k, i]) for i in order],
        }
        writer.write_message("/wrist/state", s_state, state, ns)
        writer.write_message("/wrist/tracking", s_track, track, ns)
        writer.write_message("/wrist/tip_pose", s_pose, pose, ns)
        writer.write_message("/wrist/tensions", s_tens, tens, ns)
