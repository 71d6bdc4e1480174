"""The run figures: tensions in the logs' order, the tip-force panel only for a run that had one,
2-D paths drawn on both axes with their tip-direction error, a velocity's ripple averaged."""

from __future__ import annotations

import math
from dataclasses import replace

import matplotlib.pyplot as plt
import numpy as np
import pytest

from softwrist.control.paths import CirclePath, LinePath
from softwrist.simulation.results import SimResult
from softwrist.viz.plots import moving_mean, plot_error, plot_response, plot_tensions

T = np.arange(4000) * 1e-3


def _run(path: CirclePath | LinePath, push: bool = False) -> SimResult:
    """A run that follows ``path`` exactly, tendons (1, 2, 5, 4) in the model's order."""
    u = path(T)[0]
    alpha = np.hypot(u[:, 0], u[:, 1])
    n = T.size
    return SimResult(
        t=T, alpha=alpha, alpha_dot=np.gradient(alpha, T), gamma=np.arctan2(u[:, 1], u[:, 0]),
        ux=u[:, 0], uy=u[:, 1], alpha_ref=alpha, alpha_dot_ref=np.gradient(alpha, T),
        alpha_meas=alpha, alpha_est=alpha, v=np.zeros(n),
        tensions=np.column_stack([np.full(n, k) for k in (1.0, 2.0, 5.0, 4.0)]),
        tendon_labels=(1, 2, 5, 4), tip_force=np.where(push & (T > 2) & (T < 2.01), 2.0, 0.0),
        step_t=T[::100], step_solve_time_s=np.zeros(40), step_slack=np.zeros(40),
        step_iterations=np.zeros(40, dtype=np.int64), step_ok=np.ones(40, dtype=bool),
        ux_ref=u[:, 0], uy_ref=u[:, 1],
    )  # fmt: skip


def test_tensions_follow_the_tendon_numbers_and_the_tip_force_needs_a_push() -> None:
    fig = plot_tensions(_run(LinePath()))
    (ax,) = fig.axes  # no tip force: no panel of zeros
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["F1", "F2", "F4", "F5"]
    assert [line.get_ydata()[0] for line in ax.get_lines()] == [1.0, 2.0, 4.0, 5.0]
    plt.close(fig)
    fig = plot_tensions(_run(LinePath(), push=True))
    assert len(fig.axes) == 2 and fig.axes[1].get_ylabel() == "tip force [N]"
    assert max(fig.axes[1].get_lines()[0].get_ydata()) == 2.0
    plt.close(fig)


def test_a_circle_is_drawn_on_both_axes_with_its_tip_direction_error() -> None:
    run = _run(CirclePath())
    assert not run.planar and _run(LinePath(gamma=1.0)).planar
    fig = plot_response(run)
    assert fig.axes[0].get_ylabel() == "curvature [deg]"
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels == ["ux", "ux desired", "uy", "uy desired"]
    plt.close(fig)
    off = replace(run, uy=run.uy + math.radians(2.0))  # 2 deg off in uy everywhere
    fig = plot_error(off)
    assert fig.axes[1].get_ylabel() == "tip direction error [deg]"
    uy_err = fig.axes[0].get_lines()[2].get_ydata()  # ux raw, ux mean, uy raw, uy mean
    np.testing.assert_allclose(uy_err, -2.0, atol=1e-9)
    tip = fig.axes[1].get_lines()[0].get_ydata()
    assert tip[0] == pytest.approx(2.0, rel=1e-6)  # straight: the offset is the whole angle
    assert np.all((tip > 1.8) & (tip < 2.01))  # sin(a)/a of the tangential part at 30 deg
    plt.close(fig)


def test_the_moving_mean_removes_a_fast_ripple_and_keeps_a_slow_move() -> None:
    slow = np.sin(2 * math.pi * 0.5 * T)
    ripple = 20 * np.sin(2 * math.pi * 49.0 * T)
    mean = moving_mean(T, slow + ripple)
    inner = slice(100, -100)
    assert np.max(np.abs(mean - slow)[inner]) < 0.5  # the 49 Hz ripple down 40 x or more
    with_nan = np.where(np.arange(T.size) % 10 == 3, np.nan, slow)
    assert np.max(np.abs(moving_mean(T, with_nan) - slow)[inner]) < 0.01
