"""Plots of a run, in the style of the paper's figures. matplotlib is imported inside the
functions so that importing this module costs nothing."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from softwrist.io.logs import tendon_order
from softwrist.simulation.results import SimResult

__all__ = ["moving_mean", "plot_error", "plot_response", "plot_tensions", "save_figures"]

FloatArray = NDArray[np.float64]


def _axes(ax: Any, rows: int) -> tuple[Any, Any]:
    """The figure and ``rows`` stacked axes (those of ``ax`` if given)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if ax is not None:
        return ax[0].figure, ax
    size = (7, 5.5) if rows > 1 else (7, 3.5)
    fig, axes = plt.subplots(rows, 1, figsize=size, sharex=True, constrained_layout=True)
    return fig, axes


#: Width of the triangular moving mean drawn over a velocity [s]: the rig's true alpha'
#: ripples at about 49 Hz (21 deg/s std on the robust design's hold), a solid band at the
#: scale of a 10 s run; the triangle leaves 0.6 deg/s of it.
VELOCITY_MEAN_S = 0.1


def moving_mean(t: FloatArray, x: FloatArray, window: float = VELOCITY_MEAN_S) -> FloatArray:
    """Centred triangular moving mean of ``x`` (N,) on the uniform grid ``t`` (N,) [s], of
    total width ``window`` [s] (a boxcar of half the width, applied twice: its sidelobes fall
    as 1/f^2); NaN samples are left out, the ends use the samples there are. Shape (N,)."""
    if t.size < 2:
        return x.copy()
    kernel = np.ones(max(1, round(window / 2 / float(t[1] - t[0]))) | 1)
    ok = np.isfinite(x)
    value, weight = np.where(ok, x, 0.0), ok.astype(float)
    for _ in range(2):
        value = np.convolve(value, kernel, mode="same")
        weight = np.convolve(weight, kernel, mode="same")
    return np.where(weight > 0, value / np.where(weight > 0, weight, 1.0), np.nan)


def _rippled(a: Any, t: FloatArray, x: FloatArray, label: str) -> None:
    """A signal in radians that ripples (a velocity, an error) drawn in degrees as its
    samples (faint) and their triangular moving mean."""
    (line,) = a.plot(t, np.degrees(x), lw=0.5, alpha=0.3)
    a.plot(t, np.degrees(moving_mean(t, x)), color=line.get_color(),
           label=f"{label} ({VELOCITY_MEAN_S * 1e3:g} ms mean)")  # fmt: skip


def plot_response(result: SimResult, ax: Any = None, title: str = "") -> Any:
    """Desired vs obtained position [deg] and velocity [deg/s] (the velocity's samples faint,
    their moving mean drawn over them); for a 2-D path (a circle) ux and uy against their
    references [deg] and the bending angle alpha [deg]; returns the figure."""
    fig, (a1, a2) = _axes(ax, 2)
    if not result.planar:
        u_ref = np.degrees(result.u_ref)
        for j, (name, u) in enumerate((("ux", result.ux), ("uy", result.uy))):
            (line,) = a1.plot(result.t, np.degrees(u), label=name)
            a1.plot(result.t, u_ref[:, j], "--", color=line.get_color(), label=f"{name} desired")
        a1.set_ylabel("curvature [deg]")
        a1.legend(loc="lower right", ncol=2)
        a2.plot(result.t, np.degrees(result.alpha_ref), "k--", label="desired")
        a2.plot(result.t, np.degrees(result.alpha), label="obtained")
        a2.set_ylabel("alpha [deg]")
        a2.legend(loc="lower right")
    else:
        a1.plot(result.t, np.degrees(result.alpha_ref), "k--", label="desired")
        a1.plot(result.t, np.degrees(result.alpha), label="obtained")
        a1.set_ylabel("alpha [deg]")
        a1.legend(loc="lower right")
        a2.plot(result.t, np.degrees(result.alpha_dot_ref), "k--", label="desired")
        _rippled(a2, result.t, result.alpha_dot, "obtained")
        a2.set_ylabel("alpha' [deg/s]")
        a2.legend(loc="best")
    a2.set_xlabel("t [s]")
    if title:
        a1.set_title(title)
    return fig


def plot_error(result: SimResult, ax: Any = None, title: str = "") -> Any:
    """Position [deg] and velocity [deg/s] tracking errors, reference minus obtained (the
    velocity's as its moving mean over its samples); for a 2-D path the ux and uy errors [deg]
    and the tip-direction error, the angle between the true and the desired tip tangents
    [deg]; returns the figure. Degrees, like :func:`plot_response`, so the two read together."""
    from softwrist.control.paths import tip_direction_error

    fig, (a1, a2) = _axes(ax, 2)
    if not result.planar:
        u = np.column_stack([result.ux, result.uy])
        err = result.u_ref - u
        _rippled(a1, result.t, err[:, 0], "ux")
        _rippled(a1, result.t, err[:, 1], "uy")
        a1.set_ylabel("curvature error [deg]")
        a1.legend(loc="best")
        _rippled(a2, result.t, tip_direction_error(u, result.u_ref), "angle")
        a2.set_ylabel("tip direction error [deg]")
        a2.legend(loc="best")
    else:
        a1.plot(result.t, np.degrees(result.alpha_ref - result.alpha))
        a1.set_ylabel("alpha error [deg]")
        _rippled(a2, result.t, result.alpha_dot_ref - result.alpha_dot, "error")
        a2.set_ylabel("alpha' error [deg/s]")
        a2.legend(loc="best")
    a2.set_xlabel("t [s]")
    for a in (a1, a2):
        a.grid(True, alpha=0.3)
    if title:
        a1.set_title(title)
    return fig


def plot_tensions(result: SimResult, ax: Any = None, title: str = "") -> Any:
    """Tendon tensions [N], one line per tendon labelled with the paper's tendon number, in
    the order of those numbers (the logs' column order), and the external tip force [N] when
    the run had one (a second panel); returns the figure."""
    force = np.nan_to_num(result.tip_force)
    pushed = bool(np.any(force != 0))
    if ax is not None:
        fig, axes = ax[0].figure, list(ax)
    else:
        fig, axes = _axes(None, 2) if pushed else _axes(None, 1)
        axes = list(axes) if pushed else [axes]
    a1 = axes[0]
    for j in tendon_order(result.tendon_labels):
        a1.plot(result.t, result.tensions[:, j], label=f"F{result.tendon_labels[j]}")
    a1.set_ylabel("tension [N]")
    a1.legend(loc="best", ncol=len(result.tendon_labels))
    if pushed and len(axes) > 1:
        axes[1].plot(result.t, force, color="k")
        axes[1].set_ylabel("tip force [N]")
    axes[-1].set_xlabel("t [s]")
    for a in axes:
        a.grid(True, alpha=0.3)
    if title:
        a1.set_title(title)
    return fig


FIGURES = (
    ("response.png", plot_response),
    ("error.png", plot_error),
    ("tensions.png", plot_tensions),
)  #: the figures :func:`save_figures` writes, by file name


def save_figures(result: SimResult, out_dir: str | Path, title: str = "") -> list[Path]:
    """Write ``response.png``, ``error.png`` and ``tensions.png`` into ``out_dir``; returns
    their paths."""
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    paths = []
    for name, fn in FIGURES:
        fig = fn(result, title=title)
        path = out / name
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths
