"""TAC figures: a design's paths in the bending plane, and every design's scores as bars.
matplotlib is imported inside the functions so that importing this module costs nothing."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from softwrist.simulation.user.tac import TacOutcome, TacSummary

__all__ = ["plot_tac_bars", "plot_tac_paths"]


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_tac_paths(outcomes: Sequence[TacOutcome], path: str | Path, title: str = "") -> Path:
    """Save the true paths (ux, uy) [deg] of one design's trials in the bending plane, each
    target a circle of its radius (green: completed, red: diverged, grey: timed out), to
    ``path`` (PNG). Returns the path."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 5.5), constrained_layout=True)
    colour = {"done": "tab:green", "diverged": "tab:red", "timeout": "tab:grey"}
    seen: set[str] = set()
    for o in outcomes:
        kind = "diverged" if o.diverged else ("done" if o.completed else "timeout")
        u = np.degrees(np.asarray(o.path, dtype=float).reshape(-1, 2))
        label = None if kind in seen else kind
        seen.add(kind)
        ax.plot(u[:, 0], u[:, 1], lw=0.8, color=colour[kind], label=label)
        ring = plt.Circle(tuple(np.degrees(o.target)), math.degrees(o.tolerance), fill=False,
                          color=colour[kind], lw=1.0, ls="--")  # fmt: skip
        ax.add_patch(ring)
    ax.plot(0.0, 0.0, "k+", ms=8)
    ax.set_aspect("equal")
    ax.set_xlabel("ux [deg]")
    ax.set_ylabel("uy [deg]")
    ax.grid(True, lw=0.3)
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(title, fontsize=9)
    out = Path(path)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def plot_tac_bars(summaries: Sequence[TacSummary], path: str | Path, title: str = "") -> Path:
    """Save bar charts of each design's completion rate [%], median completion time [s],
    median path efficiency [-] and median overshoot [%], diverged trials named above the
    completion bars, to ``path`` (PNG). Returns the path."""
    plt = _pyplot()
    names = [f"{s.design}\n({s.plant})" for s in summaries]
    x = np.arange(len(summaries))
    panels = [
        ("completion rate [%]", [s.completion_rate for s in summaries]),
        ("median completion time [s]", [s.time for s in summaries]),
        ("median path efficiency [-]", [s.path_efficiency for s in summaries]),
        ("median overshoot [%]", [s.overshoot for s in summaries]),
    ]
    fig, axes = plt.subplots(1, 4, figsize=(3.2 * 4, 3.6), constrained_layout=True)
    for ax, (label, values) in zip(axes, panels, strict=True):
        v = np.nan_to_num(np.asarray(values, dtype=float), nan=0.0)
        ax.bar(x, v, color="tab:blue")
        ax.set_xticks(x, names, fontsize=7, rotation=45, ha="right")
        ax.set_title(label, fontsize=9)
        ax.grid(True, axis="y", lw=0.3)
    for k, s in enumerate(summaries):
        if s.diverged:
            axes[0].annotate(f"{s.diverged} div.", (k, s.completion_rate), ha="center",
                             va="bottom", fontsize=7, color="tab:red")  # fmt: skip
    fig.suptitle(title or "TAC test, simulated user", fontsize=10)
    out = Path(path)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
