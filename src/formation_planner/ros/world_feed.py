"""The subscriptions of a viewer node (imports rclpy): the stack's topics into a
:class:`formation_planner.scene.WorldModel`.

:class:`WorldFeed` subscribes a node to (relative names, so the node's namespace moves them all):

=============================  ===============================  ==============================================
topic                          type                             use
=============================  ===============================  ==============================================
``formation/status``           std_msgs/String (JSON)           status; its ``robots`` list names the robots
``formation/markers``          visualization_msgs/MarkerArray   arena, obstacles, goal slots (each of
                                                                ``marker_topics``)
each of ``obstacle_topics``    visualization_msgs/MarkerArray   every shape is an obstacle (live, moving)
``<id>/pose``                  geometry_msgs/PoseStamped        every robot (``robots``, or those the status
                                                                names, subscribed when first named)
``<id>/plan``                  nav_msgs/Path                    every robot's plan
=============================  ===============================  ==============================================

QoS: the subscriber side of :mod:`formation_msgs_py.names`' settings; marker and obstacle topics are
TRANSIENT_LOCAL when ``latched_markers`` (default), so a viewer started late gets the markers in force
at once (a volatile publisher is then not matched: set ``latched_markers:=false`` for one).

Callbacks convert a message and hand plain values to the model, under the feed's lock; the model is
read with :meth:`WorldFeed.snapshot`.

Entry point: :class:`WorldFeed`, :class:`FeedSettings`.
"""

from __future__ import annotations

import functools
import json
import math
import threading
from dataclasses import dataclass, field
from typing import Any

from formation_msgs_py import names
from formation_msgs_py.convert import ConversionError, pose_from_msg, stamp_to_seconds
from formation_msgs_py.names import QosSettings
from formation_msgs_py.qos import profile

from ..scene import WorldModel, WorldState, marker_actions_from_msg


@dataclass(frozen=True)
class FeedSettings:
    """What a viewer subscribes to.

    Attributes
    ----------
    robots : tuple of str
        Robots to show from the start; empty: the robots ``/formation/status`` names.
    marker_topics : tuple of str
        ``MarkerArray`` topics read by namespace (the planner's ``/formation/markers``).
    obstacle_topics : tuple of str
        ``MarkerArray`` topics on which every shape is an obstacle (a topic of live obstacles).
    latched_markers : bool
        Subscribe to marker and obstacle topics TRANSIENT_LOCAL (late joiners get the markers in force).
    pose_timeout_s : float
        A robot whose pose is older than this is shown as stale, s.
    robot_radius_m : float
        A robot's radius until its goal slot gives it, m.
    """

    robots: tuple[str, ...] = ()
    marker_topics: tuple[str, ...] = (names.MARKERS_TOPIC,)
    obstacle_topics: tuple[str, ...] = ()
    latched_markers: bool = True
    pose_timeout_s: float = field(default=1.0, metadata={"gt": 0.0})
    robot_radius_m: float = field(default=0.1, metadata={"gt": 0.0})


def _plan_points(msg: Any) -> tuple[list[tuple[float, float]], float] | None:
    if msg.header.frame_id not in (names.WORLD_FRAME, ""):
        return None
    pts = [(float(p.pose.position.x), float(p.pose.position.y)) for p in msg.poses]
    if not all(math.isfinite(v) for xy in pts for v in xy):
        return None
    return pts, stamp_to_seconds(msg.header.stamp)


class WorldFeed:
    """Subscribes ``node`` to the stack's topics (see the module docstring) and keeps a model."""

    def __init__(self, node: Any, settings: FeedSettings) -> None:
        from std_msgs.msg import String
        from visualization_msgs.msg import MarkerArray

        self.node = node
        self.settings = settings
        self.lock = threading.Lock()
        self.model = WorldModel(settings.robots, settings.pose_timeout_s, settings.robot_radius_m)
        self.rejected = 0  # messages that could not be used (logged, throttled)
        self._subscribed: set[str] = set()
        marker_qos = (
            names.MARKERS_QOS if settings.latched_markers else names.subscription_qos(names.MARKERS_QOS)
        )
        for topic, only in [(t, False) for t in settings.marker_topics] + [
            (t, True) for t in settings.obstacle_topics
        ]:
            self.model.add_marker_topic(topic, obstacles_only=only)
            node.create_subscription(
                MarkerArray,
                names.relative(topic),
                functools.partial(self._on_markers, topic),
                profile(marker_qos),
            )
        node.create_subscription(
            String,
            names.relative(names.STATUS_TOPIC),
            self._on_status,
            profile(names.subscription_qos(names.STATUS_QOS)),
        )
        for rid in settings.robots:
            self._subscribe_robot(rid)

    def now_s(self) -> float:
        return float(self.node.get_clock().now().nanoseconds) * 1e-9

    def _sub(self, msg_type: Any, topic: str, cb: Any, qos: QosSettings) -> None:
        self.node.create_subscription(
            msg_type, names.relative(topic), cb, profile(names.subscription_qos(qos))
        )

    def _subscribe_robot(self, rid: str) -> None:
        if rid in self._subscribed:
            return
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Path

        self._subscribed.add(rid)
        self._sub(PoseStamped, names.pose_topic(rid), functools.partial(self._on_pose, rid), names.POSE_QOS)
        self._sub(Path, names.plan_topic(rid), functools.partial(self._on_plan, rid), names.PLAN_QOS)
        with self.lock:
            self.model.add_robot(rid)

    def _warn(self, text: str) -> None:
        self.rejected += 1
        self.node.get_logger().warning(text, throttle_duration_sec=5.0)

    def _on_markers(self, topic: str, msg: Any) -> None:
        actions = marker_actions_from_msg(msg)
        with self.lock:
            self.model.on_markers(topic, actions, self.now_s())

    def _on_status(self, msg: Any) -> None:
        try:
            st = json.loads(str(msg.data))
        except ValueError as ex:
            self._warn(f"ignoring a status that is not JSON: {ex}")
            return
        if not isinstance(st, dict):
            self._warn("ignoring a status that is not a JSON object")
            return
        with self.lock:
            new = self.model.on_status(st, self.now_s())
        for rid in new:
            self._subscribe_robot(rid)

    def _on_pose(self, rid: str, msg: Any) -> None:
        try:
            x, y, th, stamp = pose_from_msg(msg)
        except ConversionError as ex:
            self._warn(f"ignoring pose of {rid}: {ex}")
            return
        if stamp <= 0:
            stamp = self.now_s()
        with self.lock:
            self.model.on_pose(rid, x, y, th, stamp)

    def _on_plan(self, rid: str, msg: Any) -> None:
        got = _plan_points(msg)
        if got is None:
            self._warn(f"ignoring plan of {rid}: frame {msg.header.frame_id!r} or NaN points")
            return
        with self.lock:
            self.model.on_plan(rid, got[0], got[1])

    def snapshot(self) -> WorldState:
        now = self.now_s()
        with self.lock:
            return self.model.snapshot(now)
