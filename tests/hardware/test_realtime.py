"""The real-time guard (priority, garbage collector), the tracking worker and the late clock."""

from __future__ import annotations

import gc
import os
import threading

import numpy as np
import pytest

from softwrist.hardware.clock import LateClock
from softwrist.hardware.loop_types import next_cycle
from softwrist.hardware.realtime import FIFO_PRIORITY, WORKER_PRIORITY, RealtimeGuard, as_worker
from softwrist.hardware.tracking import TrackResult
from softwrist.hardware.tracking_worker import TrackingWorker
from softwrist.io.run_stats import TimingStats


def test_the_guard_keeps_the_collector_out_and_says_what_priority_it_got() -> None:
    policy = os.sched_getscheduler(0) if hasattr(os, "sched_getscheduler") else None
    was_on = gc.isenabled()
    with RealtimeGuard(True) as guard:
        assert not gc.isenabled() and gc.get_freeze_count() > 0
        if guard.priority.startswith("raised: SCHED_FIFO"):
            # the kernel's own answer, not the guard's
            assert os.sched_getscheduler(0) == os.SCHED_FIFO
            assert os.sched_getparam(0).sched_priority == FIFO_PRIORITY
            seen: list[tuple[int, int]] = []

            def worker() -> None:
                as_worker()
                seen.append((os.sched_getscheduler(0), os.sched_getparam(0).sched_priority))

            t = threading.Thread(target=worker)
            t.start()
            t.join()
            assert seen == [(os.SCHED_FIFO, WORKER_PRIORITY)]
        else:
            assert guard.priority.startswith(("raised: nice", "not raised"))
        guard.idle(1.0)  # collects, never raises
    assert gc.isenabled() == was_on and gc.get_freeze_count() == 0
    if policy is not None:
        assert os.sched_getscheduler(0) == policy


def test_a_simulated_run_changes_nothing() -> None:
    with RealtimeGuard(False) as guard:
        assert gc.isenabled()
    assert guard.priority == "not raised (simulated time)"


class _Tracker:
    def __init__(self) -> None:
        self.gate = threading.Event()
        self.seen: list[float] = []

    def update(self, image: np.ndarray, t: float = float("nan")) -> TrackResult:
        self.gate.wait(10.0)
        if t < 0:
            raise ValueError("bad frame")
        self.seen.append(t)
        return TrackResult(frame=0, t=t, detected=True, valid=True, alpha=t, gamma=0.0,
                           reproj_px=0.0)  # fmt: skip


def _wait_for(worker: TrackingWorker) -> tuple[float, TrackResult]:
    for _ in range(2000):
        got = worker.latest()
        if got is not None:
            return got
        threading.Event().wait(0.005)
    raise AssertionError("the worker tracked nothing")


def test_the_worker_tracks_the_newest_frame_with_its_exposure_time() -> None:
    tracker = _Tracker()
    worker = TrackingWorker(tracker)
    image = np.zeros((4, 4), np.uint8)
    try:
        worker.submit((0.1, image))
        threading.Event().wait(0.05)  # the worker has taken 0.1 and waits at the gate
        worker.submit((0.2, image))
        worker.submit((0.3, image))  # replaces 0.2, which is never tracked
        tracker.gate.set()
        t, res = _wait_for(worker)
        if t == 0.1:
            t, res = _wait_for(worker)
        assert (t, res.alpha) == (0.3, 0.3)
        assert 0.2 not in tracker.seen and worker.dropped >= 1
        worker.submit((-1.0, image))
        with pytest.raises(ValueError, match="bad frame"):
            for _ in range(2000):
                worker.latest()
                threading.Event().wait(0.005)
    finally:
        tracker.gate.set()
        worker.close()


def test_the_late_clock_misses_the_deadlines_it_is_told_to() -> None:
    dt = 0.01
    clock = LateClock(dt, late_fraction=0.4, seed=3)
    late = 0
    for k in range(4000):
        clock.sleep_until(k * dt)
        late += clock.now() > k * dt + 1e-12
        clock.t = k * dt  # judge each draw alone
    assert late / 4000 == pytest.approx(0.4, abs=0.03)
    burst = LateClock(dt, burst_every=10, burst=5)
    timing = TimingStats(dt)
    k = 0
    while k < 100:
        burst.sleep_until(k * dt)
        k = next_cycle(k + 1, burst.now(), dt, timing)
    assert timing.skipped == 5 * (burst.calls // 10)
