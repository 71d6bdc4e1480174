"""What keeps a real-time loop's own cost small: scheduling priority and the garbage collector.

:class:`RealtimeGuard` is entered around a real-time run of :class:`~.loop.RigLoop`
(``docs/timing.md``):

* **priority**: where the platform allows it, every Python thread of the process (the loop,
  the link's, the virtual rig's emulated device) is put in the ``SCHED_FIFO`` class at
  :data:`FIFO_PRIORITY` (Linux, with ``CAP_SYS_NICE`` or root); the workers that render and track
  the camera's frames, started during the run, call :func:`as_worker` and drop to
  :data:`WORKER_PRIORITY`, below it (a frame is several milliseconds of work that a FIFO thread
  does not share); OpenCV's own thread pool, whose workers spin while they wait for work, is
  reduced to one thread for the run; else the process's nice value is lowered to :data:`NICE`
  (``os.setpriority``); else nothing is changed.
  :attr:`RealtimeGuard.priority` says which (the run report prints it); on exit the previous
  classes and nice value are restored;
* **garbage collection**: everything allocated in the set-up is moved out of the collector's
  generations (``gc.freeze``), the automatic collector is switched off, and :meth:`idle`
  collects the youngest generation in the idle part of a cycle (the time left before the next
  deadline), the middle one every :data:`MIDDLE_EVERY` idle calls, so that a collection never
  lands in the middle of a cycle. On exit the collector is switched back on.
"""

from __future__ import annotations

import gc
import os
import sys
import threading
from types import TracebackType

__all__ = ["FIFO_PRIORITY", "IDLE_MARGIN_S", "NICE", "WORKER_PRIORITY", "RealtimeGuard",
           "as_worker"]  # fmt: skip

#: SCHED_FIFO priority of the loop's threads (1..99; low: above every normal process, below
#: the kernel's own real-time threads)
FIFO_PRIORITY = 20
#: SCHED_FIFO priority of the frame workers (render, tracking), below the loop's
WORKER_PRIORITY = 10
#: nice value asked for when SCHED_FIFO is refused
NICE = -10
#: a collection runs only when at least this much time is left before the next deadline [s]
IDLE_MARGIN_S = 2e-3
#: the middle generation is collected at every this many idle collections
MIDDLE_EVERY = 50


def as_worker() -> None:
    """Called first in a worker thread started during a run: a thread that inherited the
    loop's SCHED_FIFO priority drops to :data:`WORKER_PRIORITY` (anything else: nothing)."""
    fifo = getattr(os, "SCHED_FIFO", None)
    try:
        if fifo is not None and os.sched_getscheduler(0) == fifo:
            if os.sched_getparam(0).sched_priority > WORKER_PRIORITY:
                os.sched_setscheduler(0, fifo, os.sched_param(WORKER_PRIORITY))
    except OSError:
        pass  # lowering one's own priority is always allowed; nothing else to do


def _threads() -> list[int]:
    """The kernel thread ids of this process's Python threads (the loop, the link's, the
    emulated device's): not the pools of native libraries (OpenCV, BLAS), whose workers spin
    while they wait for work and would keep a real-time thread's core."""
    return [t.native_id for t in threading.enumerate() if t.native_id is not None]


class RealtimeGuard:
    """Priority and garbage collection for one real-time run (module docstring).

    Parameters
    ----------
    enabled : bool
        False: a no-op (a simulated-time run), :attr:`priority` says so.
    """

    def __init__(self, enabled: bool = True) -> None:
        self.enabled = enabled
        self.priority = "not raised (simulated time)" if not enabled else "not raised"
        self._saved: list[tuple[int, int, int]] = []  # (tid, policy, priority)
        self._nice: int | None = None
        self._idle = 0
        self._gc_was_on = False
        self._cv_threads: int | None = None

    def __enter__(self) -> RealtimeGuard:
        if not self.enabled:
            return self
        self.priority = self._raise()
        cv2 = sys.modules.get("cv2")
        self._cv_threads = cv2.getNumThreads() if cv2 is not None else None
        if cv2 is not None:
            cv2.setNumThreads(1)
        gc.collect()
        gc.freeze()
        self._gc_was_on = gc.isenabled()
        gc.disable()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if not self.enabled:
            return
        if self._gc_was_on:
            gc.enable()
        gc.unfreeze()
        cv2 = sys.modules.get("cv2")
        if cv2 is not None and self._cv_threads is not None:
            cv2.setNumThreads(self._cv_threads)
        self._restore()

    def _raise(self) -> str:
        """SCHED_FIFO for every thread, else a lower nice value; what was done."""
        fifo = getattr(os, "SCHED_FIFO", None)
        if fifo is not None and hasattr(os, "sched_setscheduler"):
            saved: list[tuple[int, int, int]] = []
            try:
                for tid in _threads():
                    try:
                        policy, prio = os.sched_getscheduler(tid), os.sched_getparam(tid)
                    except OSError:
                        continue  # the thread ended meanwhile
                    os.sched_setscheduler(tid, fifo, os.sched_param(FIFO_PRIORITY))
                    saved.append((tid, policy, prio.sched_priority))
                self._saved = saved
                return (
                    f"raised: SCHED_FIFO priority {FIFO_PRIORITY} (frame workers {WORKER_PRIORITY})"
                )
            except OSError as exc:
                self._saved = saved
                self._restore()
                refused = f"SCHED_FIFO refused ({exc.strerror})"
        else:
            refused = "no SCHED_FIFO on this platform"
        try:
            before = os.getpriority(os.PRIO_PROCESS, 0)
            os.setpriority(os.PRIO_PROCESS, 0, NICE)
            self._nice = before
            return f"raised: nice {NICE} ({refused})"
        except (OSError, AttributeError) as exc:
            reason = getattr(exc, "strerror", None) or type(exc).__name__
            return f"not raised ({refused}; nice {NICE} refused: {reason})"

    def _restore(self) -> None:
        for tid, policy, prio in self._saved:
            try:
                os.sched_setscheduler(tid, policy, os.sched_param(prio))
            except OSError:
                pass  # the thread ended
        self._saved = []
        if self._nice is not None:
            try:
                os.setpriority(os.PRIO_PROCESS, 0, self._nice)
            except OSError:
                pass  # lowering a raised priority back needs no privilege; nothing to do
            self._nice = None

    def idle(self, left_s: float) -> None:
        """The idle part of a cycle, ``left_s`` [s] before the next deadline: collect the
        youngest generation (every :data:`MIDDLE_EVERY` calls the middle one) if at least
        :data:`IDLE_MARGIN_S` is left."""
        if not self.enabled or left_s < IDLE_MARGIN_S:
            return
        self._idle += 1
        gc.collect(1 if self._idle % MIDDLE_EVERY == 0 else 0)
