"""A goal pose as a goal formation (formation_msgs_py.goal_pose), without ROS."""

from __future__ import annotations

import math

import pytest

from formation_msgs_py.goal import GoalError
from formation_msgs_py.goal_pose import goal_from_pose, yaw_of


def q_yaw(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


@pytest.mark.parametrize("yaw", [0.0, 0.7, math.pi / 2, -2.5, math.pi - 1e-9])
def test_the_shape_is_centred_at_the_pose_and_faces_its_heading(yaw):
    req = goal_from_pose("world", (1.5, -0.25, 0.3), q_yaw(yaw), "triangle", 0.5, "jetbot2", "g1")
    assert req.shape == "triangle" and req.centre == (1.5, -0.25) and req.spacing == 0.5
    assert req.heading == pytest.approx(yaw) and req.leader == "jetbot2" and req.goal_id == "g1"
    assert yaw_of(*q_yaw(yaw)) == pytest.approx(yaw)


def test_an_unnormalised_quaternion_and_a_leading_slash_are_taken():
    x, y, z, w = q_yaw(1.0)
    req = goal_from_pose("/world", (0.0, 0.0, 0.0), (3 * x, 3 * y, 3 * z, 3 * w), "V", 0.55)
    assert req.heading == pytest.approx(1.0) and req.leader is None


@pytest.mark.parametrize(
    ("frame", "pos", "quat", "shape", "spacing", "why"),
    [
        ("map", (0, 0, 0), q_yaw(0), "V", 0.5, "frame 'map', not 'world'"),
        ("", (0, 0, 0), q_yaw(0), "V", 0.5, "frame '', not 'world'"),
        ("world", (math.nan, 0, 0), q_yaw(0), "V", 0.5, "position.x is nan"),
        ("world", (0, math.inf, 0), q_yaw(0), "V", 0.5, "position.y is inf"),
        ("world", (0, 0, 0), (0.0, 0.0, math.nan, 1.0), "V", 0.5, "orientation.z is nan"),
        ("world", (0, 0, 0), (0.0, 0.0, 0.0, 0.0), "V", 0.5, "zero quaternion"),
        ("world", (0, 0, 0), (math.sin(0.4), 0.0, 0.0, math.cos(0.4)), "V", 0.5, "tilts 46 degrees"),
        ("world", (0, 0, 0), q_yaw(0), "hexagon", 0.5, "unknown shape 'hexagon'"),
        ("world", (0, 0, 0), q_yaw(0), "V", 0.0, "spacing must be > 0"),
    ],
)
def test_a_bad_goal_pose_is_refused_with_the_reason(frame, pos, quat, shape, spacing, why):
    with pytest.raises(GoalError) as ei:
        goal_from_pose(frame, pos, quat, shape, spacing)
    assert why in str(ei.value)
