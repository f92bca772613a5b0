"""Topic names, frame ids and QoS settings of the formation stack (pure: no ROS import).

Per-robot topics live under the robot's namespace, which is its id (``/<id>/pose``); a node started
with ``--ros-args -r __ns:=/<id>`` uses the relative names (``pose``, ``plan``, ``cmd_vel``).

========================  ===============================  ==========================================
topic                     type                             meaning
========================  ===============================  ==========================================
``/<id>/pose``            geometry_msgs/PoseStamped        robot pose in ``world``, stamped at capture
``/<id>/plan``            nav_msgs/Path                    plan; each pose stamped with its due time
``/<id>/cmd_vel``         geometry_msgs/Twist (or          velocity command to the robot
                          TwistStamped, by parameter)
``/<id>/ground_truth``    geometry_msgs/PoseStamped        simulator truth (for the synthetic camera)
``/formation/goal``       std_msgs/String (JSON)           goal formation (see formation_msgs_py.goal)
``/formation/status``     std_msgs/String (JSON)           planner state, solve times, rejections
``/formation/markers``    visualization_msgs/MarkerArray   obstacles, plans, goal slots (RViz)
``/tracker/status``       std_msgs/String (JSON)           tracker frame rate, latency, robots seen
``/tracker/image``        sensor_msgs/Image                annotated camera image (optional)
========================  ===============================  ==========================================
"""

from __future__ import annotations

from dataclasses import dataclass

#: Frame of every pose and plan: the floor, metres, x along the arena's long side.
WORLD_FRAME = "world"

GOAL_TOPIC = "/formation/goal"
STATUS_TOPIC = "/formation/status"
MARKERS_TOPIC = "/formation/markers"
TRACKER_STATUS_TOPIC = "/tracker/status"
TRACKER_IMAGE_TOPIC = "/tracker/image"

POSE = "pose"
PLAN = "plan"
CMD_VEL = "cmd_vel"
GROUND_TRUTH = "ground_truth"


def robot_topic(robot_id: str, name: str) -> str:
    """Absolute name of a per-robot topic: ``robot_topic("jetbot1", POSE) == "/jetbot1/pose"``."""
    return f"/{robot_id}/{name}"


def pose_topic(robot_id: str) -> str:
    return robot_topic(robot_id, POSE)


def plan_topic(robot_id: str) -> str:
    return robot_topic(robot_id, PLAN)


def cmd_vel_topic(robot_id: str) -> str:
    return robot_topic(robot_id, CMD_VEL)


def ground_truth_topic(robot_id: str) -> str:
    return robot_topic(robot_id, GROUND_TRUTH)


@dataclass(frozen=True)
class QosSettings:
    """A QoS profile described without ROS types (see :mod:`formation_msgs_py.qos`)."""

    depth: int
    reliable: bool
    transient_local: bool


#: Poses: a fresh pose matters more than every pose (sensor data semantics).
POSE_QOS = QosSettings(depth=5, reliable=False, transient_local=False)
#: Plans and commands: small, every one matters, no history for late joiners.
PLAN_QOS = QosSettings(depth=5, reliable=True, transient_local=False)
CMD_QOS = QosSettings(depth=5, reliable=True, transient_local=False)
#: Goals and status: latched, so a late subscriber sees the last one.
GOAL_QOS = QosSettings(depth=5, reliable=True, transient_local=True)
STATUS_QOS = QosSettings(depth=5, reliable=True, transient_local=True)
MARKERS_QOS = QosSettings(depth=1, reliable=True, transient_local=True)
IMAGE_QOS = QosSettings(depth=2, reliable=False, transient_local=False)
