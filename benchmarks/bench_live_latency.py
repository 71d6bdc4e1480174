"""How long a live command takes from its source to the live path the rig loop's design reads.

Run:  .venv/bin/python benchmarks/bench_live_latency.py [--commands N] [--write-figures]
      (the ROS 2 row needs rclpy: run it with .venv-ros/bin/python, as ``make test-ros`` does)

Each source sends N velocity commands, 10 ms apart, and the time from the send (the Python
call, the ``$U`` frame written to a pseudo-terminal's master, the ROS 2 publish) to the
command's push into :class:`~softwrist.control.live_command.LiveCommands` is measured in wall
time (``time.perf_counter``, one process). The serial reader is
:class:`~softwrist.hardware.live_sources.SerialCommands` on a real pseudo-terminal (a UART adds
its transmission, 2.0-3.0 ms for a 23-34 byte frame at 115200 baud, docs/protocol.md); the ROS
row is the bridge's subscription spun in a thread as fast as it can (in the rig loop the bridge
is spun once a cycle, so a message waits up to one period more). A recorded file has no
transport: a command is pushed in the first cycle at or after its time, 0 to 1 period late by
construction. In every case the design reads the path at its next cycle (up to one period,
10 ms at 100 Hz). ``--write-figures`` writes ``docs/figures/live-latency.json``
(docs/live.md); a shared machine's load is in the file.
"""

from __future__ import annotations

import argparse
import math
import os
import threading
import time
from typing import Any

import numpy as np

from figures import load, print_table, write_figure
from softwrist.control.live_command import LiveCommand, LiveCommands
from softwrist.hardware import codec
from softwrist.hardware.clock import SimulatedClock
from softwrist.hardware.live_sources import LiveDrive, SerialCommands, user_command


class TimedPath(LiveCommands):
    """A live path that records when each command is pushed [perf_counter s]."""

    def __init__(self) -> None:
        super().__init__(math.pi / 4)
        self.pushed: list[float] = []

    def push(self, command: LiveCommand) -> None:
        self.pushed.append(time.perf_counter())
        super().push(command)


def _wait(path: TimedPath, count: int, seconds: float = 5.0) -> None:
    deadline = time.perf_counter() + seconds
    while len(path.pushed) < count:
        if time.perf_counter() > deadline:
            raise RuntimeError(f"only {len(path.pushed)} of {count} commands arrived")
        time.sleep(1e-5)


def python_api(n: int) -> list[float]:
    """LiveDrive.command from another thread than the loop's."""
    path = TimedPath()
    drive = LiveDrive(path)
    drive._clock = SimulatedClock()  # attached to no loop: its clock only stamps
    sent = []
    for k in range(n):
        sent.append(time.perf_counter())
        drive.command("velocity", (0.1 * math.sin(k), 0.0))
        time.sleep(0.01)
    return [p - s for p, s in zip(path.pushed, sent, strict=True)]


def serial_line(n: int) -> list[float]:
    """``$U`` frames written to a pseudo-terminal, read by SerialCommands."""
    master, slave = os.openpty()
    path, source = TimedPath(), SerialCommands(os.ttyname(slave))
    source.start(path, SimulatedClock())
    sent = []
    try:
        for k in range(n):
            frame = codec.encode(user_command(k, "velocity", (0.1 * math.sin(k), -0.2)))
            sent.append(time.perf_counter())
            os.write(master, frame)
            _wait(path, k + 1)
            time.sleep(0.01)
    finally:
        source.close()
        os.close(master)
        os.close(slave)
    return [p - s for p, s in zip(path.pushed, sent, strict=True)]


def ros_topic(n: int) -> list[float] | None:
    """NODE/live_velocity published by a peer node, taken by the bridge's subscription."""
    try:
        import rclpy
        from geometry_msgs.msg import Vector3Stamped
    except ImportError:
        return None
    from softwrist.hardware.ros_bridge import RosBridge

    bridge = RosBridge(0.075, "softwrist_latency")
    peer: Any = rclpy.create_node("latency_peer", context=bridge.context)
    pub = peer.create_publisher(Vector3Stamped, "/softwrist_latency/live_velocity", 10)
    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set():
            bridge.spin_once(0.001)

    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()
    try:
        deadline = time.perf_counter() + 20.0
        while bridge.live_received == 0:  # discovery
            if time.perf_counter() > deadline:
                raise RuntimeError("no ROS discovery in 20 s")
            pub.publish(Vector3Stamped())
            time.sleep(0.05)
        time.sleep(0.3)
        out, first = [], bridge.live_received
        for k in range(n):
            msg = Vector3Stamped()
            msg.vector.x = 0.1 * math.sin(k)
            sent = time.perf_counter()
            pub.publish(msg)
            end = sent + 5.0
            while bridge.live_received < first + k + 1:  # seen within 10 us of the callback
                if time.perf_counter() > end:
                    raise RuntimeError("a ROS message was lost")
                time.sleep(1e-5)
            out.append(time.perf_counter() - sent)
            time.sleep(0.01)
    finally:
        stop.set()
        spinner.join(timeout=2.0)
        peer.destroy_node()
        bridge.close()
    return out


def _row(name: str, lat: list[float] | None, note: str) -> list[str]:
    if lat is None:
        return [name, "-", "-", "-", note + " (rclpy not installed: not measured)"]
    ms = np.asarray(lat) * 1e3
    return [name, f"{np.median(ms):.3f}", f"{np.percentile(ms, 99):.3f}", f"{ms.max():.3f}", note]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--commands", type=int, default=200, help="commands per source (200)")
    ap.add_argument("--write-figures", action="store_true", help="write live-latency.json")
    args = ap.parse_args()
    start = load()
    columns = ["source", "median [ms]", "p99 [ms]", "max [ms]", "to the path, then"]
    rows = [
        _row("Python API", python_api(args.commands), "the next cycle (<= 1 period)"),
        _row(
            "serial $U (pty)",
            serial_line(args.commands),
            "+ UART 2-3 ms at 115200 baud; the next cycle",
        ),
        _row(
            "ROS 2 topic",
            ros_topic(args.commands),
            "+ up to 1 period to the bridge's spin in the cycle",
        ),
        ["command file", "0", "-", "1 period", "pushed in the first cycle at or after its time"],
    ]
    print_table(columns, rows)
    if args.write_figures:
        write_figure(
            "live-latency",
            f"benchmarks/bench_live_latency.py --commands {args.commands} --write-figures",
            columns=columns,
            rows=rows,
            note="wall time from a live command's send to its push into the live path, one "
            "process, 10 ms between commands",
            load_at_start=start,
        )


if __name__ == "__main__":
    main()
