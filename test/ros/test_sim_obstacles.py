"""The simulated lab plays the camera for the scenario's moving and appearing obstacles: what it
publishes on ``/formation/obstacles`` (pure), and over ROS: standing still until the robots first
move, then moving at the scenario's velocity, stamped so that the planner predicts them right."""

from __future__ import annotations

import time

import numpy as np
import pytest

from formation_msgs_py import names
from formation_msgs_py.convert import obstacles_from_msg
from formation_msgs_py.obstacles import ObstacleAction
from formation_planner.ros.settings import REPO_ROOT
from formation_planner.ros.sim_node import SIM_OBSTACLE_NS, dynamic_obstacles, obstacle_updates
from formation_planner.scenario import load_scenario

from .conftest import Probe, wait_until

SCEN_DIR = REPO_ROOT / "config" / "scenarios" / "dynamic"


def test_the_updates_follow_the_scenario_clock() -> None:
    box = load_scenario(SCEN_DIR / "moving_box_02.yaml")
    which = dynamic_obstacles(box)
    assert which == (0,)
    (u,) = obstacle_updates(box, which, 3.0, True, 7, 0.8)
    assert u.action is ObstacleAction.ADD and u.name == f"{SIM_OBSTACLE_NS}/0" and u.label == "box"
    assert u.velocity == (0.0, -0.2) and u.stamp_ns == 7 and u.lifetime_s == 0.8
    assert np.array(u.vertices).min(axis=0) == pytest.approx([-1.25, 1.1 - 0.6])  # 3 s at 0.2 m/s
    (still,) = obstacle_updates(box, which, 0.0, False, 7, 0.8)  # before the robots move
    assert still.velocity == (0.0, 0.0) and np.array(still.vertices).min(axis=0) == pytest.approx(
        [-1.25, 1.1]
    )
    app = load_scenario(SCEN_DIR / "appearing_box.yaml")
    (gone,) = obstacle_updates(app, dynamic_obstacles(app), 4.9, True, 7, 0.8)
    assert gone.action is ObstacleAction.DELETE and gone.name == "sim/0"  # not there yet
    (there,) = obstacle_updates(app, dynamic_obstacles(app), 5.0, True, 7, 0.8)
    assert there.action is ObstacleAction.ADD and there.velocity == (0.0, 0.0)
    static = load_scenario(SCEN_DIR.parent / "seed_4.yaml")
    assert dynamic_obstacles(static) == ()  # the planner has those from the file


@pytest.mark.ros
def test_the_sim_node_publishes_them_from_the_first_motion(probe: Probe) -> None:
    from geometry_msgs.msg import Twist
    from rclpy.parameter import Parameter
    from visualization_msgs.msg import MarkerArray

    from formation_planner.ros.sim_node import SimNode

    got = probe.collect(MarkerArray, names.OBSTACLES_TOPIC, names.OBSTACLES_QOS)
    cmd = probe.publisher(Twist, names.cmd_vel_topic("jetbot1"), names.CMD_QOS)
    node = SimNode(
        context=probe.ctx,
        parameter_overrides=[Parameter("scenario_file", value=str(SCEN_DIR / "moving_box_02.yaml"))],
    )
    probe.add(node)
    try:
        wait_until(lambda: len(got) >= 5, 10.0, "obstacle messages")
        ups, errors = obstacles_from_msg(got[-1][1])
        assert errors == [] and len(ups) == 1 and ups[0].velocity == (0.0, 0.0)  # nobody moved yet
        assert np.array(ups[0].vertices).min(axis=0) == pytest.approx([-1.25, 1.1])
        wait_until(lambda: cmd.get_subscription_count() > 0, 5.0, "the sim's cmd_vel subscription")
        cmd.publish(Twist())  # a zero command is no motion: the clock does not start
        time.sleep(0.3)
        assert obstacles_from_msg(got[-1][1])[0][0].velocity == (0.0, 0.0)
        moving = Twist()
        moving.linear.x = 0.1
        cmd.publish(moving)
        t_cmd = probe.now()
        wait_until(lambda: obstacles_from_msg(got[-1][1])[0][0].velocity == (0.0, -0.2), 5.0, "a moving box")
        time.sleep(1.0)
        (u,), _ = obstacles_from_msg(got[-1][1])
        age = u.stamp_ns * 1e-9 - t_cmd  # how long it has moved (the clock started at the command)
        y_min = float(np.array(u.vertices)[:, 1].min())
        assert y_min == pytest.approx(1.1 - 0.2 * age, abs=0.02)
        assert u.lifetime_s > 0  # it vanishes from the planner when the simulator stops
    finally:
        node.destroy_node()
