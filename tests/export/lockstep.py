"""Two controllers stepped side by side in one closed loop (the first one drives the plant)."""

from __future__ import annotations

import numpy as np

from softwrist.control.command import Command, Controller2D, Frame, PathLike


class Lockstep:
    """Steps ``driver`` and ``shadow`` with the same inputs; records their relative difference.

    ``errors`` holds, per step, max |a - b| / max(max |a|, floor) over the tensions and over the
    travels (each vector relative to its own size); ``travel`` the largest absolute travel
    difference of each step [m].
    """

    def __init__(self, driver: Controller2D, shadow: Controller2D) -> None:
        self.driver, self.shadow, self.Ts = driver, shadow, driver.Ts
        self.errors: list[float] = []
        self.travel: list[float] = []
        self.frames = self.missing = self.outer = 0

    def reset(self, path: PathLike) -> None:
        self.driver.reset(path)
        self.shadow.reset(path)

    def follow(self, path: PathLike) -> None:
        self.driver.follow(path)
        self.shadow.follow(path)

    def update(self, t: float, frame: Frame | None) -> Command:
        a = self.driver.update(t, frame)
        b = self.shadow.update(t, frame)
        self.frames += frame is not None
        self.missing += frame is None
        self.outer += a.mpc is not None
        assert (a.mpc is None) == (b.mpc is None), f"outer steps differ at t = {t}"
        for x, y, floor in ((a.tensions, b.tensions, 1e-3), (a.travel, b.travel, 1e-6)):
            self.errors.append(float(np.max(np.abs(x - y)) / max(float(np.max(np.abs(x))), floor)))
        self.travel.append(float(np.max(np.abs(a.travel - b.travel))))
        return a


def conditioning_bound(H: np.ndarray) -> float:
    """eps cond(H): how far apart two backward-stable solvers of a QP with Hessian ``H`` may put
    its minimiser, relative to its size (a perturbation of the data by eps moves z by up to
    cond(H) eps). The bound on C (sw_qp) against Python (DAQP) per step of a run."""
    return float(np.finfo(np.float64).eps * np.linalg.cond(H))
