"""DriverCore: the driver's loop without ROS (safety gate + tracking + latency compensation)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formation_planner.dynamics import integrate_exact
from jetbot_driver.core import DriverCore, predict_pose
from jetbot_driver.safety import StopReason
from jetbot_driver.settings import DriverSettings


def line_plan(t0, v=0.2, n=60, dt=0.1):
    times = t0 + dt * np.arange(n + 1)
    states = np.stack([v * (times - t0), np.zeros(n + 1), np.zeros(n + 1)], axis=1)
    return times, states, np.tile([v, 0.0], (n, 1))


def run(core, t0, t1, x, dt=0.05, pose_until=math.inf, latency=0.0, plan=None):
    """Simulate the robot under the core's commands from ``t0`` to ``t1``. Poses (captured ``latency`` s
    before they arrive) stop arriving after ``pose_until``; ``plan`` is re-sent every 0.5 s."""
    cmds, history = [], [(t0 - 1.0, x[0].copy())]
    t = t0
    last_plan = -math.inf
    while t < t1:
        if plan is not None and t - last_plan >= 0.5:
            core.on_plan(*plan, stamp=t, received=t)
            last_plan = t
        if t <= pose_until:
            captured = [p for tc, p in history if tc <= t - latency + 1e-9][-1]
            core.on_pose(*captured, stamp=t - latency, received=t)
        c = core.step(t)
        cmds.append((t, c))
        x = integrate_exact(x, np.array([c.v]), np.array([c.omega]), dt)
        t += dt
        history.append((t, x[0].copy()))
    return cmds, x


def test_follows_a_plan_and_stops_within_the_pose_timeout():
    core = DriverCore(DriverSettings())
    cmds, x = run(core, 0.0, 4.0, np.zeros((1, 3)), pose_until=2.0, plan=line_plan(0.0))
    moving = [t for t, c in cmds if c.v > 0.05]
    assert moving and min(moving) < 0.2  # moves at once
    stop_t = min(t for t, c in cmds if t > 2.0 and c.stopped)
    assert stop_t - 2.0 <= DriverSettings().timeouts.pose_timeout_s + 0.05 + 1e-9
    assert all(
        c.reason is StopReason.POSE_STALE and c.v == 0 and c.omega == 0 for t, c in cmds if t >= stop_t
    )
    assert 0.35 < x[0, 0] < 0.6  # followed the 0.2 m/s plan for ~2.5 s


def test_stops_without_a_plan_when_the_plan_ends_and_when_it_is_stale():
    s = DriverSettings()
    core = DriverCore(s)
    core.on_pose(0.0, 0.0, 0.0, stamp=10.0, received=10.0)
    assert core.step(10.0).reason is StopReason.NO_PLAN
    times, states, inputs = line_plan(9.0, n=5)  # ends at 9.5 s
    core.on_plan(times, states, inputs, stamp=9.9, received=9.9)
    assert core.step(10.0).reason is StopReason.PLAN_FINISHED
    core.on_plan(*line_plan(8.0), stamp=8.0, received=8.0)  # made 2 s ago (> 1.5 s)
    assert core.step(10.0).reason is StopReason.PLAN_STALE
    core.on_plan(*line_plan(9.8), stamp=9.8, received=9.8)
    assert core.step(10.0).reason is None
    core.shutting_down = True
    c = core.step(10.0)
    assert (c.v, c.omega, c.reason) == (0.0, 0.0, StopReason.SHUTDOWN)


def test_older_poses_than_the_newest_are_ignored():
    core = DriverCore(DriverSettings())
    core.on_pose(1.0, 0.0, 0.0, stamp=5.0, received=5.0)
    core.on_pose(9.0, 9.0, 0.0, stamp=4.9, received=5.01)
    assert core.pose is not None and core.pose[0] == 1.0


def test_predict_pose_integrates_the_commands_since_capture():
    cmds = [(0.0, 0.2, 0.0), (1.0, 0.0, 1.0)]  # 0.2 m/s until 1 s, then turn in place
    p = predict_pose(np.zeros(3), cmds, 0.5, 2.0)
    assert p == pytest.approx([0.1, 0.0, 1.0])


def test_latency_compensation_removes_the_offset_of_old_poses():
    def final_x(comp, latency):
        core = DriverCore(DriverSettings(latency_compensation=comp))
        _, x = run(core, 0.0, 4.0, np.zeros((1, 3)), latency=latency, plan=line_plan(0.0, v=0.25))
        return x[0, 0]

    on_time = final_x(False, 0.0)
    # without compensation a pose 0.15 s old looks v * 0.15 behind, so the robot runs that far ahead of
    # its plan (the along-track gain cancels the apparent lag); with compensation it is on the plan
    assert final_x(False, 0.15) - on_time == pytest.approx(0.25 * 0.15, abs=0.005)
    assert abs(final_x(True, 0.15) - on_time) < 0.002


def test_the_estop_stops_while_poses_and_plans_keep_coming_and_the_release_resumes():
    core = DriverCore(DriverSettings())
    cmds, x = run(core, 0.0, 1.0, np.zeros((1, 3)), plan=line_plan(0.0))
    assert cmds[-1][1].v > 0.1
    core.estop = True
    stopped, x = run(core, 1.0, 2.0, x, plan=line_plan(0.0))
    assert all((c.v, c.omega, c.reason) == (0.0, 0.0, StopReason.ESTOP) for _, c in stopped)
    assert core.status(2.0)["estop"] is True and core.status(2.0)["reason"] == "estop"
    core.estop = False
    resumed, _ = run(core, 2.0, 2.5, x, plan=line_plan(0.0))  # the same plan: it is ahead now
    assert resumed[0][1].reason is None and resumed[-1][1].v > 0.1


def test_a_one_pose_plan_that_is_already_due_stops_at_once():
    """The stop plan of a stopping planner: one pose at the robot, due now."""
    core = DriverCore(DriverSettings())
    run(core, 0.0, 1.0, np.zeros((1, 3)), plan=line_plan(0.0))
    core.on_pose(0.2, 0.0, 0.0, stamp=1.0, received=1.0)
    core.on_plan(np.array([1.0]), np.array([[0.2, 0.0, 0.0]]), np.zeros((0, 2)), stamp=1.0, received=1.01)
    c = core.step(1.01)
    assert (c.v, c.omega, c.reason) == (0.0, 0.0, StopReason.PLAN_FINISHED)


def _world(obstacles=()):
    from formation_msgs_py.world import WorldInfo

    return WorldInfo(0.0, (-5.0, 5.0, -5.0, 5.0), 0.2, {"me": 0.08, "other": 0.08}, tuple(obstacles))


def test_the_safety_filter_stops_the_robot_short_of_a_robot_its_plan_drives_into():
    """The plan goes straight through a robot parked 1 m ahead: the driver stops short of it; without
    the world (no filter) the same plan is followed into it."""
    for with_world in (True, False):
        core = DriverCore(DriverSettings())
        core.starting = False
        if with_world:
            core.on_world(_world(), "me")
        x = np.zeros((1, 3))
        plan = line_plan(0.0, v=0.25, n=80)
        t, closest = 0.0, math.inf
        last_plan = -math.inf
        while t < 8.0:
            if t - last_plan >= 0.5:
                core.on_plan(*plan, stamp=t, received=t)
                last_plan = t
            core.on_pose(*x[0], stamp=t, received=t)
            core.on_neighbour_pose("other", 1.0, 0.0, t)
            c = core.step(t)
            x = integrate_exact(x, np.array([c.v]), np.array([c.omega]), 0.05)
            closest = min(closest, 1.0 - float(x[0, 0]))
            t += 0.05
        if with_world:
            assert 0.2 - 1e-3 <= closest < 0.22, closest  # stopped just short of d_min
            assert core.status(t)["filter"] == "robot"
        else:
            assert closest < 0.0  # drove through it


def test_the_safety_filter_keeps_clear_of_an_obstacle_moving_into_the_path():
    """A box moving at 0.15 m/s across the straight plan: never inside it (body clearance >= 0)."""
    box = ("box", ((0.8, -1.3), (1.2, -1.3), (1.2, -0.9), (0.8, -0.9)), (0.0, 0.15))
    core = DriverCore(DriverSettings())
    core.starting = False
    core.on_world(_world([box]), "me")
    x = np.zeros((1, 3))
    plan = line_plan(0.0, v=0.25, n=120)
    t, worst = 0.0, math.inf
    while t < 12.0:
        if round(t / 0.05) % 10 == 0:
            core.on_plan(*plan, stamp=t, received=t)
        core.on_pose(*x[0], stamp=t, received=t)
        c = core.step(t)
        x = integrate_exact(x, np.array([c.v]), np.array([c.omega]), 0.05)
        t += 0.05
        y0 = -1.3 + 0.15 * t  # the box's bottom edge now
        dx = max(0.8 - x[0, 0], 0.0, x[0, 0] - 1.2)
        dy = max(y0 - x[0, 1], 0.0, x[0, 1] - (y0 + 0.4))
        worst = min(worst, math.hypot(dx, dy) - 0.08 if dx or dy else -1.0)
    assert worst >= -1e-3, worst
