"""Camera tracking off the control thread: a worker that tracks the newest frame.

In a real-time run :class:`~.loop.RigLoop` hands each camera frame (exposure time, image) to a
:class:`TrackingWorker` and takes back, once, the newest frame the worker has tracked, with its
exposure time, so that tracking (several milliseconds a frame) never sits in a control cycle.
A frame handed over while the worker is still busy replaces the one waiting (the newest wins;
:attr:`TrackingWorker.dropped` counts those replaced). An exception of the tracker is raised
again by the next :meth:`TrackingWorker.latest`, in the loop's thread.
"""

from __future__ import annotations

import threading

import numpy as np
from numpy.typing import NDArray

from softwrist.hardware.loop_types import FrameTracker
from softwrist.hardware.realtime import as_worker
from softwrist.hardware.tracking import TrackResult

__all__ = ["TrackingWorker"]

Image = NDArray[np.uint8]


class TrackingWorker:
    """A thread running ``tracker.update`` on the newest frame (module docstring).

    Parameters
    ----------
    tracker : FrameTracker
        The loop's tracker (used by this thread only while the worker runs).
    """

    def __init__(self, tracker: FrameTracker) -> None:
        self.tracker = tracker
        self._cv = threading.Condition()
        self._waiting: tuple[float, Image] | None = None
        self._done: tuple[float, TrackResult] | None = None
        self._error: BaseException | None = None
        self._stop = False
        self.dropped = 0
        self._thread = threading.Thread(target=self._run, name="softwrist-tracker", daemon=True)
        self._thread.start()

    def submit(self, frame: tuple[float, Image]) -> None:
        """Track ``frame`` (exposure time [s], image) next, replacing one still waiting."""
        with self._cv:
            if self._waiting is not None:
                self.dropped += 1
            self._waiting = frame
            self._cv.notify()

    def latest(self) -> tuple[float, TrackResult] | None:
        """The newest tracked frame (exposure time [s], result) since the last call, or None.

        Raises
        ------
        Exception
            What the tracker raised on a frame.
        """
        with self._cv:
            if self._error is not None:
                error, self._error = self._error, None
                raise error
            out, self._done = self._done, None
        return out

    def _run(self) -> None:
        as_worker()
        while True:
            with self._cv:
                while self._waiting is None and not self._stop:
                    self._cv.wait()
                if self._stop:
                    return
                t, image = self._waiting  # type: ignore[misc]
                self._waiting = None
            try:
                res = self.tracker.update(image, t)
            except Exception as exc:  # handed to the loop's thread
                with self._cv:
                    self._error = exc
                continue
            with self._cv:
                self._done = (t, res)

    def close(self) -> None:
        """Stop the thread (the frame being tracked is finished first)."""
        with self._cv:
            self._stop = True
            self._cv.notify()
        self._thread.join(timeout=2.0)
