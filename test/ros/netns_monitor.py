"""A watcher for the network-namespace test (test_netns.py), run inside one namespace.

``python netns_monitor.py watch ID [ID ...]``: prints one JSON line per observation on stdout, flushed:
the planner's status (``k: status``), every robot's pose at most 20 times a second (``k: pose``, stamp,
x, y), each robot's ground truth and commands at most 20 times a second (``k: truth``, ``k: cmd``), and
every driver status (``k: driver``). Each line has ``t``, this process's monotonic clock, for order only.

``python netns_monitor.py chat talk|listen SECONDS``: a talker or a listener on ``/netns_chat`` (the
multicast check: prints ``heard`` when the listener gets a message).

The ROS environment (domain, discovery, static peers) comes from the caller.
"""

from __future__ import annotations

import contextlib
import functools
import json
import sys
import threading
import time
from typing import Any

import rclpy
from geometry_msgs.msg import PoseStamped, Twist
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import String

from formation_msgs_py import names
from formation_msgs_py.qos import profile

LOCK = threading.Lock()
PERIOD_S = 0.05


def emit(**fields: Any) -> None:
    fields["t"] = round(time.monotonic(), 4)
    with LOCK:
        sys.stdout.write(json.dumps(fields) + "\n")
        sys.stdout.flush()


class Watch(Node):
    def __init__(self, ids: list[str]) -> None:
        super().__init__("netns_monitor")
        self._last: dict[tuple[str, str], float] = {}
        sub = functools.partial
        self.create_subscription(
            String, names.STATUS_TOPIC, self.on_status, profile(names.subscription_qos(names.STATUS_QOS))
        )
        for rid in ids:
            q = profile(names.subscription_qos(names.POSE_QOS))
            self.create_subscription(PoseStamped, names.pose_topic(rid), sub(self.on_pose, rid, "pose"), q)
            self.create_subscription(
                PoseStamped, names.ground_truth_topic(rid), sub(self.on_pose, rid, "truth"), q
            )
            self.create_subscription(
                Twist,
                names.cmd_vel_topic(rid),
                sub(self.on_cmd, rid),
                profile(names.subscription_qos(names.CMD_QOS)),
            )
            self.create_subscription(
                String,
                names.driver_status_topic(rid),
                sub(self.on_driver, rid),
                profile(names.subscription_qos(names.DRIVER_STATUS_QOS)),
            )

    def due(self, key: tuple[str, str]) -> bool:
        now = time.monotonic()
        if now - self._last.get(key, -1e9) < PERIOD_S:
            return False
        self._last[key] = now
        return True

    def on_status(self, msg: Any) -> None:
        d = json.loads(msg.data)
        goal = d.get("goal") or {}
        emit(
            k="status",
            state=d["state"],
            stale=d.get("stale"),
            goal_id=goal.get("id"),
            source=goal.get("source"),
            goals=goal.get("goals"),
        )

    def on_pose(self, rid: str, kind: str, msg: Any) -> None:
        if self.due((kind, rid)):
            s = msg.header.stamp
            p = msg.pose.position
            emit(k=kind, r=rid, s=s.sec + 1e-9 * s.nanosec, x=p.x, y=p.y)

    def on_cmd(self, rid: str, msg: Any) -> None:
        moving = abs(msg.linear.x) > 1e-9 or abs(msg.angular.z) > 1e-9
        if self.due(("cmd", rid)) or not moving:
            emit(k="cmd", r=rid, v=msg.linear.x, w=msg.angular.z)

    def on_driver(self, rid: str, msg: Any) -> None:
        d = json.loads(msg.data)
        emit(k="driver", r=rid, state=d.get("state"), reason=d.get("reason"))


def chat(role: str, seconds: float) -> None:
    node = Node(f"netns_chat_{role}")
    heard: list[Any] = []
    if role == "talk":
        pub = node.create_publisher(String, "/netns_chat", 10)
    else:
        node.create_subscription(String, "/netns_chat", heard.append, 10)
    end = time.monotonic() + seconds
    while time.monotonic() < end and not heard:
        if role == "talk":
            pub.publish(String(data="hello"))
        rclpy.spin_once(node, timeout_sec=0.1)
    if heard:
        print("heard", flush=True)
    node.destroy_node()


def main(argv: list[str]) -> int:
    rclpy.init()
    try:
        if argv[0] == "chat":
            chat(argv[1], float(argv[2]))
            return 0
        node = Watch(argv[1:])
        ex = SingleThreadedExecutor()
        ex.add_node(node)
        with contextlib.suppress(KeyboardInterrupt, ExternalShutdownException):
            ex.spin()
        return 0
    finally:
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
