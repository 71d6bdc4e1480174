"""Plots of a run, in the style of the paper's figures. matplotlib is imported inside the
functions so that importing this module costs nothing."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from softwrist.simulation.results import SimResult

__all__ = ["plot_error", "plot_response", "plot_tensions", "save_figures"]


def _axes(ax: Any, rows: int) -> tuple[Any, Any]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if ax is not None:
        return ax[0].figure, ax
    fig, axes = plt.subplots(rows, 1, figsize=(7, 5.5), sharex=True, constrained_layout=True)
    return fig, axes


def plot_response(result: SimResult, ax: Any = None, title: str = "") -> Any:
    """Desired vs obtained position [deg] and velocity [deg/s]; returns the figure."""
    fig, (a1, a2) = _axes(ax, 2)
    a1.plot(result.t, np.degrees(result.alpha_ref), "k--", label="desired")
    a1.plot(result.t, np.degrees(result.alpha), label="obtained")
    a1.set_ylabel("alpha [deg]")
    a1.legend(loc="lower right")
    a2.plot(result.t, np.degrees(result.alpha_dot_ref), "k--", label="desired")
    a2.plot(result.t, np.degrees(result.alpha_dot), label="obtained")
    a2.set_ylabel("alpha' [deg/s]")
    a2.set_xlabel("t [s]")
    if title:
        a1.set_title(title)
    return fig


def plot_error(result: SimResult, ax: Any = None, title: str = "") -> Any:
    """Position [deg] and velocity [deg/s] tracking errors, reference minus obtained; returns
    the figure. Degrees, like :func:`plot_response`, so the two figures read together."""
    fig, (a1, a2) = _axes(ax, 2)
    a1.plot(result.t, np.degrees(result.alpha_ref - result.alpha))
    a1.set_ylabel("alpha error [deg]")
    a2.plot(result.t, np.degrees(result.alpha_dot_ref - result.alpha_dot))
    a2.set_ylabel("alpha' error [deg/s]")
    a2.set_xlabel("t [s]")
    for a in (a1, a2):
        a.grid(True, alpha=0.3)
    if title:
        a1.set_title(title)
    return fig


def plot_tensions(result: SimResult, ax: Any = None, title: str = "") -> Any:
    """Tendon tensions [N], one line per tendon labelled with the paper's tendon number, and
    the external tip force [N]; returns the figure."""
    fig, (a1, a2) = _axes(ax, 2)
    for j, label in enumerate(result.tendon_labels):
        a1.plot(result.t, result.tensions[:, j], label=f"F{label}")
    a1.set_ylabel("tension [N]")
    a1.legend(loc="best", ncol=len(result.tendon_labels))
    a2.plot(result.t, result.tip_force, color="k")
    a2.set_ylabel("tip force [N]")
    a2.set_xlabel("t [s]")
    for a in (a1, a2):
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
