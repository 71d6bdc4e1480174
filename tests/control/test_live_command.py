"""Live commands: velocity integrated in closed form, poses held or followed through the
shaper (its plan, continuous across every switch), the bending limit, the held preview, and
pushes from threads while the path is read."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest

from softwrist.control.live_command import LiveCommand, LiveCommands
from softwrist.control.live_preview import held_preview, is_live
from softwrist.control.target_shaper import ShaperLimits, TargetShaper
from softwrist.errors import ConfigError


def test_velocity_commands_integrate_to_the_piecewise_linear_closed_form() -> None:
    path = LiveCommands(1.0)
    path.velocity(0.1, (0.2, -0.1))
    path.velocity(0.6, (-0.4, 0.3))
    t = np.array([0.0, 0.05, 0.1, 0.35, 0.6, 0.8, 1.1])
    u, ud, udd = path(t)
    # by hand: rest until 0.1; then (0.2, -0.1) t'; from 0.6 on (0.1, -0.05) + (-0.4, 0.3) t''
    at_06 = np.array([0.2, -0.1]) * 0.5
    want = [np.zeros(2), np.zeros(2), np.zeros(2), np.array([0.2, -0.1]) * 0.25, at_06,
            at_06 + np.array([-0.4, 0.3]) * 0.2, at_06 + np.array([-0.4, 0.3]) * 0.5]  # fmt: skip
    assert np.allclose(u, np.array(want), atol=1e-15)
    assert np.allclose(ud[3], (0.2, -0.1)) and np.allclose(ud[-1], (-0.4, 0.3))
    assert np.all(udd == 0.0)
    assert is_live(path)


def test_a_pose_is_held_and_its_rate_is_zero() -> None:
    path = LiveCommands(1.0)
    path.velocity(0.0, (1.0, 0.0))
    path.pose(0.3, (-0.2, 0.4))
    latest = path.latest  # what a shaper of live targets reads: the command as received
    assert latest is not None and (latest.t, latest.kind, latest.u) == (0.3, "pose", (-0.2, 0.4))
    u, ud, _ = path(np.array([0.2, 0.3, 5.0]))
    assert np.allclose(u[0], (0.2, 0.0))
    assert np.allclose(u[1:], (-0.2, 0.4)) and np.all(ud[1:] == 0.0)
    # the design's preview of it: the pose at the step's instant, held, at rest
    pu, pud = held_preview(path, 0.31, 5)
    assert np.allclose(pu, (-0.2, 0.4)) and np.all(pud == 0.0)


LIMITS = ShaperLimits(velocity=1.0, acceleration=5.0, jerk=100.0, braking=2.0, bend_max=1.0)


def test_a_pose_through_the_shaper_is_the_shapers_plan_and_is_previewed() -> None:
    """From rest a shaped pose is what a shaper of its own plans for that target at that time
    (the shaper is the one way a target is followed), and the path says it is not live while
    the plan is in force: its future is the plan, a preview."""
    path = LiveCommands(1.0, shaper=TargetShaper(LIMITS))
    path.pose(1.0, (0.3, 0.4))
    alone = TargetShaper(LIMITS)
    alone.command(1.0, (0.3, 0.4))
    t = np.linspace(0.0, 3.0, 301)
    for a, b in zip(path(t), alone(t), strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-15)
    assert not is_live(path)
    assert np.allclose(path(np.array([3.0]))[0], (0.3, 0.4))
    path.velocity(3.0, (0.1, 0.0))  # a velocity command: integrated, the preview held again
    assert is_live(path)
    assert np.allclose(path(np.array([3.5]))[0], (0.35, 0.4))


def test_a_switch_between_commands_is_continuous_in_pose_velocity_and_acceleration() -> None:
    """A pose while a velocity command is in force, a new pose mid-move, then a velocity
    command mid-move: the path's pose is continuous everywhere, its rate and acceleration are
    where the shaper takes over (the finite difference of the pose across each switch)."""
    path = LiveCommands(1.0, shaper=TargetShaper(LIMITS))
    path.velocity(0.0, (0.2, -0.1))
    path.pose(0.5, (-0.3, 0.5))  # from (0.1, -0.05) moving at (0.2, -0.1)
    path.pose(0.8, (0.4, 0.2))  # mid-move
    path.velocity(1.1, (0.0, 0.3))  # mid-move again: from where the plan is, at that rate
    h = 1e-6
    for ts in (0.5, 0.8):
        u, ud, udd = path(np.array([ts - h, ts, ts + h]))
        np.testing.assert_allclose(u[2] - u[0], 2 * h * ud[1], atol=1e-9)
        np.testing.assert_allclose(ud[2] - ud[0], 2 * h * udd[1], atol=1e-5)
    u, ud, _ = path(np.array([0.5 - h, 0.5]))
    np.testing.assert_allclose(ud[1], (0.2, -0.1), atol=1e-9)  # the velocity command's rate
    u, ud, _ = path(np.array([1.1 - h, 1.1, 1.6]))
    np.testing.assert_allclose(u[1], u[0], atol=1e-5)  # continuous into the velocity command
    np.testing.assert_allclose(u[2], u[1] + 0.5 * np.array([0.0, 0.3]), atol=1e-12)
    assert path.received == 4 and path.now[0] == 1.1


def test_a_command_at_the_newest_ones_time_replaces_it() -> None:
    """A velocity command and a pose pushed in one cycle (one stamp): the pose's plan starts
    from the state before the velocity command, at rest here, as a shaper of its own plans."""
    for t in (0.0, 0.4):
        path = LiveCommands(1.0, shaper=TargetShaper(LIMITS))
        path.velocity(t, (0.5, 0.5))
        path.pose(t, (0.3, -0.2))
        alone = TargetShaper(LIMITS)
        alone.command(t, (0.3, -0.2))
        tt = np.linspace(0.0, 2.0, 201)
        for a, b in zip(path(tt), alone(tt), strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-15)


def test_a_shaper_wider_than_the_path_is_refused() -> None:
    with pytest.raises(ConfigError, match="bend_max"):
        LiveCommands(0.5, shaper=TargetShaper(LIMITS))


def test_the_bending_limit_stops_the_pose_radially() -> None:
    path = LiveCommands(0.5)
    path.velocity(0.0, (0.3, 0.4))  # |w| = 0.5 rad/s: at the limit after 1 s
    u, ud, _ = path(np.array([0.5, 1.0, 3.0]))
    assert np.allclose(np.hypot(u[:, 0], u[:, 1]), [0.25, 0.5, 0.5])
    assert np.allclose(u[2], (0.3, 0.4)) and np.all(ud[2] == 0.0)
    path.velocity(3.0, (-0.3, 0.0))  # from the limit back inside
    u, _, _ = path(np.array([4.0]))
    assert np.allclose(u[0], (0.0, 0.4))
    path.pose(5.0, (3.0, 4.0))  # a target beyond it: the limit along its direction
    assert np.allclose(path(np.array([5.0]))[0][0], (0.3, 0.4))
    assert path.now[0] == 5.0 and np.allclose(path.now[1], (0.3, 0.4))


def test_commands_are_validated() -> None:
    with pytest.raises(ConfigError, match="kind"):
        LiveCommand(0.0, "jump", (0.0, 0.0))  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="finite"):
        LiveCommand(0.0, "pose", (math.nan, 0.0))
    with pytest.raises(ConfigError, match="bend_max"):
        LiveCommands(0.0)


def test_an_early_stamp_takes_effect_at_the_newest_time() -> None:
    path = LiveCommands(1.0)
    path.velocity(1.0, (0.1, 0.0))
    path.velocity(0.9, (0.0, 0.0))  # a thread stamped it before the newest: now, at 1.0
    u, ud, _ = path(np.array([1.0, 2.0]))
    assert np.allclose(u, 0.0) and np.all(ud == 0.0)


def test_pushes_from_threads_while_the_path_is_read() -> None:
    """Four source threads push 500 velocity commands each while the loop's thread reads the
    path: no evaluation sees a half-written segment, every command is counted, and the pose is
    the integral of what was pushed, summed here from the threads' own record (the path keeps
    all 2000 segments, to be read back from t = 0)."""
    path = LiveCommands(3.0, keep=4096)
    errors: list[BaseException] = []
    stamps = iter(np.arange(1, 2001) * 1e-3)  # one clock: stamps handed out in order
    lock = threading.Lock()
    pushed: list[tuple[float, float]] = []

    def source(sign: float) -> None:
        try:
            for k in range(500):
                rate = sign * (1.0 if k % 2 else -0.5)
                with lock:  # stamp and push together, as a source stamping on arrival does
                    t = float(next(stamps))
                    pushed.append((t, rate))
                    path.velocity(t, (rate, 0.0))
        except BaseException as exc:  # pragma: no cover - the failure being tested for
            errors.append(exc)

    threads = [threading.Thread(target=source, args=(s,)) for s in (1.0, -1.0, 0.5, -0.25)]
    for th in threads:
        th.start()
    reads = 0
    while any(th.is_alive() for th in threads) or reads == 0:
        u, ud, _ = path(np.linspace(0.0, 2.5, 64))
        assert u.shape == ud.shape == (64, 2) and np.all(np.isfinite(u))
        reads += 1
    for th in threads:
        th.join()
    assert not errors and path.received == 2000
    t = np.array([p[0] for p in pushed])
    w = np.array([p[1] for p in pushed])
    truth = float(np.sum(w[:-1] * np.diff(t)))  # the integral up to the last command
    assert path(np.array([t[-1]]))[0][0, 0] == pytest.approx(truth, abs=1e-12)
    assert path.now[0] == t[-1] and path.now[2][0] == w[-1]


def test_a_long_session_holds_a_bounded_history_and_the_window_that_matters() -> None:
    """100,000 commands (poses through the shaper and velocity commands, 1-50 ms apart, in
    simulated time, about 40 minutes of it): the path never holds more than its ``keep``
    segments, nor its shaper more plans, and over what its readers can ask for (from the oldest
    segment held through the present to a second of preview after it) it equals, bit for bit,
    a path that keeps everything; a time before that is refused."""
    keep, count = 64, 100_000
    bounded = LiveCommands(1.0, shaper=TargetShaper(LIMITS, keep=keep), keep=keep)
    everything = LiveCommands(1.0, shaper=TargetShaper(LIMITS, keep=count), keep=count)
    rng = np.random.default_rng(23)
    gaps = rng.uniform(1e-3, 0.05, count)
    poses = rng.random(count) < 0.2
    values = rng.uniform(-0.8, 0.8, (count, 2))
    t, most = 0.0, 0
    for k in range(count):
        t += float(gaps[k])
        kind = "pose" if poses[k] else "velocity"
        command = LiveCommand(t, kind, (float(values[k, 0]), float(values[k, 1])))
        bounded.push(command)
        everything.push(command)
        assert bounded.shaper is not None
        most = max(most, bounded.held, bounded.shaper.held)
        if k % 2500 == 0 or k == count - 1:
            since = max(bounded.held_since, 0.0)
            tt = np.concatenate([np.linspace(since, t, 25), t + np.linspace(0.0, 1.0, 25)])
            for a, b in zip(bounded(tt), everything(tt), strict=True):
                np.testing.assert_array_equal(a, b)
    assert most == keep  # the bound is reached and never passed
    # the shaper lets go with the path: the plans of about one command in five held, no more
    assert bounded.shaper is not None and bounded.shaper.held <= keep // 2
    assert everything.held == count  # the reference kept every segment
    assert bounded.received == count
    with pytest.raises(ConfigError, match="oldest segment held"):
        bounded(np.array([bounded.held_since - 1e-3]))


def test_the_shaper_refuses_a_time_before_its_oldest_plan_once_one_was_let_go() -> None:
    shaper = TargetShaper(LIMITS, keep=2)
    for k in range(3):
        shaper.command(0.5 * k, (0.1 * (k + 1), 0.0))
    assert shaper.held == 2
    shaper(np.array([0.5]))  # the oldest plan held
    with pytest.raises(ConfigError, match="oldest plan held"):
        shaper(np.array([0.4]))
    with pytest.raises(ConfigError, match="keep"):
        LiveCommands(1.0, shaper=TargetShaper(LIMITS, keep=8), keep=16)
