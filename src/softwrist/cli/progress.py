"""Progress of the long commands: a tqdm bar on a terminal, plain lines elsewhere (a log file, CI,
a pipe), so a run of more than a few seconds is never silent."""

from __future__ import annotations

import sys
import time
from types import TracebackType
from typing import Any

__all__ = ["Progress"]


class Progress:
    """Progress towards ``total`` (runs, or seconds of simulated time) on stderr.

    Parameters
    ----------
    total : float
        Where the work ends (in ``unit``).
    desc : str
        What is being done.
    unit : str
        Unit of ``total`` ("run", "s").
    every_s : float
        Without a terminal: at most one line per this many seconds of wall time [s].
    """

    def __init__(self, total: float, desc: str, unit: str = "s", every_s: float = 5.0) -> None:
        self.total, self.desc, self.unit, self.every_s = total, desc, unit, every_s
        self.done = 0.0
        self._bar: Any = None
        self._t0 = self._last = time.monotonic()
        if sys.stderr.isatty():
            from tqdm import tqdm

            fmt = "{l_bar}{bar}| {n:.3g}/{total:.3g} {unit} [{elapsed}<{remaining}]"
            self._bar = tqdm(
                total=total, desc=desc, unit=unit, file=sys.stderr, leave=False, bar_format=fmt
            )

    def update_to(self, done: float, note: str = "") -> None:
        """The work has reached ``done`` (in ``unit``); ``note`` says what just finished."""
        step, self.done = done - self.done, done
        if self._bar is not None:
            self._bar.update(step)
            if note:
                self._bar.set_postfix_str(note, refresh=False)
            return
        now = time.monotonic()
        if now - self._last >= self.every_s or done >= self.total:
            self._last = now
            left = (now - self._t0) / done * (self.total - done) if done > 0 else float("nan")
            tail = f" ({note})" if note else ""
            line = f"{self.desc}: {done:.4g}/{self.total:.4g} {self.unit}, {now - self._t0:.0f} s"
            print(f"{line}, about {left:.0f} s left{tail}", file=sys.stderr)

    def close(self) -> None:
        """Remove the bar (a terminal) or leave the last line (elsewhere)."""
        if self._bar is not None:
            self._bar.close()

    def __enter__(self) -> Progress:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
