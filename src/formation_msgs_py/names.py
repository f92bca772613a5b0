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
``/<id>/driver_status``   std_msgs/String (JSON)           driver state and why it stops (safety gate)
``/formation/goal``       std_msgs/String (JSON)           goal formation (see formation_msgs_py.goal)
``/formation/goal_pose``  geometry_msgs/PoseStamped        the current formation shape placed at a pose
                                                           in ``world`` (RViz/Foxglove "2D Goal Pose";
                                                           formation_msgs_py.goal_pose)
``/formation/status``     std_msgs/String (JSON)           planner state, solve times, rejections
``/formation/markers``    visualization_msgs/MarkerArray   obstacles, plans, goal slots (RViz)
``/formation/obstacles``  visualization_msgs/MarkerArray   obstacles that change at run time: one marker
                                                           per obstacle (formation_msgs_py.obstacles)
``/tracker/status``       std_msgs/String (JSON)           tracker frame rate, latency, robots seen
``/tracker/image``        sensor_msgs/Image                annotated camera image (optional)
``/formation/estop``      std_msgs/Bool                    emergency stop: true stops every robot until
                                                           a false arrives (latched both ways)
``/diagnostics``          diagnostic_msgs/DiagnosticArray  every node's health at 1 Hz
``/formation/world``      std_msgs/String (JSON)           arena, d_min, radii, obstacles for the drivers'
                                                           safety filters (formation_msgs_py.world)
========================  ===============================  ==========================================

QoS (see the ``*_QOS`` settings below; :mod:`formation_msgs_py.qos` builds the rclpy profiles): poses and
ground truth best effort, plans and commands reliable, goal / e-stop / status / markers / obstacles /
driver status reliable and transient local on the publishing side. Subscribers take their side from
:func:`subscription_qos`: TRANSIENT_LOCAL where a late joiner must see the last message (the goal and
the e-stop: a planner that restarts sees the goal still published, a driver that restarts sees a
standing stop), VOLATILE everywhere else (matches any publisher). A transient-local subscriber does
not match a volatile publisher, so ``ros2 topic pub`` to ``/formation/goal`` or ``/formation/estop``
needs ``--qos-durability transient_local --qos-reliability reliable``.

Node names: ``formation_planner``, ``jetbot_driver``, ``jetbot_motors``, ``formation_sim``,
``formation_record``, ``formation_replay``, ``formation_goal``, ``formation_obstacle``, ``formation_estop``,
``formation_demo``
(constants ``*_NODE`` below).
"""

from __future__ import annotations

from dataclasses import dataclass

#: Frame of every pose and plan: the floor, metres, x along the arena's long side.
WORLD_FRAME = "world"

GOAL_TOPIC = "/formation/goal"
GOAL_POSE_TOPIC = "/formation/goal_pose"
STATUS_TOPIC = "/formation/status"
MARKERS_TOPIC = "/formation/markers"
OBSTACLES_TOPIC = "/formation/obstacles"
TRACKER_STATUS_TOPIC = "/tracker/status"
TRACKER_IMAGE_TOPIC = "/tracker/image"
ESTOP_TOPIC = "/formation/estop"
WORLD_TOPIC = "/formation/world"
DIAGNOSTICS_TOPIC = "/diagnostics"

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
    #: Subscribers ask for TRANSIENT_LOCAL too (late joiners get the last message); only meaningful
    #: with ``transient_local`` publishers (see :func:`subscription_qos`).
    latched_subscribers: bool = False


#: Poses: a fresh pose matters more than every pose (sensor data semantics).
POSE_QOS = QosSettings(depth=5, reliable=False, transient_local=False)
#: Plans and commands: small, every one matters, no history for late joiners.
PLAN_QOS = QosSettings(depth=5, reliable=True, transient_local=False)
CMD_QOS = QosSettings(depth=5, reliable=True, transient_local=False)
#: Goals and status: latched, so a late subscriber sees the last one. The goal's subscribers are
#: transient local too: a planner that (re)starts while a goal sender still publishes gets its goal.
GOAL_QOS = QosSettings(depth=5, reliable=True, transient_local=True, latched_subscribers=True)
#: Queue depth of the planner's goal subscription: a burst of goals waits here while the callback
#: (which only stores the newest, ``formation_planner.ros.goals.GoalInbox``) catches up; beyond this
#: depth DDS would drop the oldest without a trace.
GOAL_SUBSCRIPTION_DEPTH = 100
STATUS_QOS = QosSettings(depth=5, reliable=True, transient_local=True)
#: Goal poses: what RViz's and Foxglove's goal tools publish (reliable, volatile). The planner's
#: subscription is best effort (:data:`GOAL_POSE_SUBSCRIPTION_QOS`), which matches any publisher.
GOAL_POSE_QOS = QosSettings(depth=5, reliable=True, transient_local=False)
GOAL_POSE_SUBSCRIPTION_QOS = QosSettings(depth=5, reliable=False, transient_local=False)
MARKERS_QOS = QosSettings(depth=1, reliable=True, transient_local=True)
IMAGE_QOS = QosSettings(depth=2, reliable=False, transient_local=False)
#: Live obstacles: reliable (a DELETE must not be lost), transient local on the publishing side (a
#: recorder or a viewer that joins late sees the last message of every running publisher). The
#: planner subscribes VOLATILE, so it matches any publisher (``ros2 topic pub`` included): the tracker
#: and the simulator re-send their obstacles with every frame, and an obstacle sent once by
#: ``formation-obstacle`` is known to the planner that confirmed it (a restarted planner needs it sent
#: again).
OBSTACLES_QOS = QosSettings(depth=10, reliable=True, transient_local=True)
#: Queue depth of the planner's obstacle subscription (bursts from several publishers wait here; the
#: callback only converts and stores).
OBSTACLES_SUBSCRIPTION_DEPTH = 50
#: Emergency stop: reliable and transient local on both sides, so a node that starts (or restarts)
#: while a stop stands (its publisher is still running) sees it at once.
ESTOP_QOS = QosSettings(depth=1, reliable=True, transient_local=True, latched_subscribers=True)
#: The world of the safety filters (formation_msgs_py.world): latched both ways, a driver that starts
#: late gets the newest one.
WORLD_QOS = QosSettings(depth=1, reliable=True, transient_local=True, latched_subscribers=True)
#: Diagnostics: the form every ROS driver uses (reliable, volatile, a short history).
DIAGNOSTICS_QOS = QosSettings(depth=10, reliable=True, transient_local=False)


# --- appended by the ROS node suite ------------------------------------------------------------------

DRIVER_STATUS = "driver_status"

#: Message types (``package/msg/Type``, the form rosbags and ``ros2 topic`` use) of the stack's topics.
POSE_TYPE = "geometry_msgs/msg/PoseStamped"
PLAN_TYPE = "nav_msgs/msg/Path"
TWIST_TYPE = "geometry_msgs/msg/Twist"
TWIST_STAMPED_TYPE = "geometry_msgs/msg/TwistStamped"
STRING_TYPE = "std_msgs/msg/String"
MARKERS_TYPE = "visualization_msgs/msg/MarkerArray"
BOOL_TYPE = "std_msgs/msg/Bool"
DIAGNOSTICS_TYPE = "diagnostic_msgs/msg/DiagnosticArray"
IMAGE_TYPE = "sensor_msgs/msg/Image"

#: Node names.
PLANNER_NODE = "formation_planner"
DRIVER_NODE = "jetbot_driver"
SIM_NODE = "formation_sim"
RECORD_NODE = "formation_record"
REPLAY_NODE = "formation_replay"
GOAL_NODE = "formation_goal"
OBSTACLE_NODE = "formation_obstacle"
DEMO_NODE = "formation_demo"
MOTORS_NODE = "jetbot_motors"
ESTOP_NODE = "formation_estop"

#: Ground truth: like poses (the synthetic camera wants the newest one).
GROUND_TRUTH_QOS = QosSettings(depth=5, reliable=False, transient_local=False)
#: The driver's status: latched, so a late subscriber learns why a robot is stopped.
DRIVER_STATUS_QOS = QosSettings(depth=1, reliable=True, transient_local=True)


def driver_status_topic(robot_id: str) -> str:
    return robot_topic(robot_id, DRIVER_STATUS)


def relative(topic: str) -> str:
    """``/jetbot1/pose`` -> ``jetbot1/pose``: the name resolved in a node's namespace."""
    return topic.lstrip("/")


def subscription_qos(s: QosSettings) -> QosSettings:
    """The subscriber side of ``s``: same depth and reliability; TRANSIENT_LOCAL durability when ``s``
    says its late joiners must see the last message (``latched_subscribers``: the goal, the e-stop),
    else VOLATILE (matches any publisher; a transient-local subscriber does not match a volatile
    publisher such as a plain ``ros2 topic pub``)."""
    latched = s.transient_local and s.latched_subscribers
    return QosSettings(
        depth=s.depth, reliable=s.reliable, transient_local=latched, latched_subscribers=latched
    )


#: Per-robot topic suffix -> (message type, publisher QoS).
ROBOT_TOPICS: dict[str, tuple[str, QosSettings]] = {
    POSE: (POSE_TYPE, POSE_QOS),
    PLAN: (PLAN_TYPE, PLAN_QOS),
    CMD_VEL: (TWIST_TYPE, CMD_QOS),
    GROUND_TRUTH: (POSE_TYPE, GROUND_TRUTH_QOS),
    DRIVER_STATUS: (STRING_TYPE, DRIVER_STATUS_QOS),
}

#: Stack-wide topics -> (message type, publisher QoS).
FORMATION_TOPICS: dict[str, tuple[str, QosSettings]] = {
    GOAL_TOPIC: (STRING_TYPE, GOAL_QOS),
    GOAL_POSE_TOPIC: (POSE_TYPE, GOAL_POSE_QOS),
    STATUS_TOPIC: (STRING_TYPE, STATUS_QOS),
    MARKERS_TOPIC: (MARKERS_TYPE, MARKERS_QOS),
    OBSTACLES_TOPIC: (MARKERS_TYPE, OBSTACLES_QOS),
    TRACKER_STATUS_TOPIC: (STRING_TYPE, STATUS_QOS),
    ESTOP_TOPIC: (BOOL_TYPE, ESTOP_QOS),
    WORLD_TOPIC: (STRING_TYPE, WORLD_QOS),
    DIAGNOSTICS_TOPIC: (DIAGNOSTICS_TYPE, DIAGNOSTICS_QOS),
}


def topic_info(topic: str) -> tuple[str, QosSettings] | None:
    """Message type and publisher QoS of one of the stack's topics (absolute name), or None.

    ``/<id>/cmd_vel`` is reported as ``Twist``; a driver switched to ``TwistStamped`` publishes that
    type instead (recorders should take the type a publisher offers).
    """
    if topic in FORMATION_TOPICS:
        return FORMATION_TOPICS[topic]
    parts = topic.strip("/").split("/")
    if len(parts) == 2 and parts[1] in ROBOT_TOPICS:
        return ROBOT_TOPICS[parts[1]]
    return None


def robot_topics(
    robot_ids: list[str] | tuple[str, ...], kinds: tuple[str, ...] = (POSE, PLAN, CMD_VEL)
) -> list[str]:
    """Absolute names of the per-robot topics ``kinds`` for every robot, robot by robot."""
    return [robot_topic(r, k) for r in robot_ids for k in kinds]
