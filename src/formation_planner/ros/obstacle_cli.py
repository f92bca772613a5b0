"""``formation-obstacle``: add, move or remove an obstacle at run time, and see what the planner has.

Usage::

    formation-obstacle add box --box 0.5 0.0 0.4 0.3                 # centre x y, width, height (m)
    formation-obstacle add wall --vertices 0 -1  0.2 -1  0.2 1  0 1  # a convex polygon, x y pairs (m)
    formation-obstacle add person --disc 1.0 -1.2 0.25 --velocity 0 0.3 --lifetime 20
    formation-obstacle move box --box 0.8 0.2 0.4 0.3                # a new shape / place for box
    formation-obstacle remove box
    formation-obstacle remove --all                                  # every live obstacle
    formation-obstacle list
    formation-obstacle ... --ros-args -r __ns:=/lab                  # ROS arguments last

An obstacle is named ``NS`` or ``NS/ID`` (``box`` is ``box/0``: the marker's ``ns`` and ``id``). It is
published once on ``/formation/obstacles`` (``visualization_msgs/MarkerArray``, one marker:
:mod:`formation_msgs_py.obstacles`), stamped now, once the planner subscribes; the command then waits
for ``/formation/status`` to show it taken (``world.live`` with this stamp), removed, or refused (with
the planner's reason). The planner uses it from its next replan. ``--velocity`` makes it move from
where it is given, now, at constant velocity (m/s); ``--lifetime`` drops it that many seconds later.

The obstacle lives in the planner that confirmed it: a restarted planner does not know it (send it
again). ``move`` and ``remove`` need an obstacle the planner has (``list`` shows them).

Exit status: 0 taken, 1 refused by the planner (or no such obstacle), 2 bad arguments, 3 no planner
answered within ``--timeout``.

Entry point: :func:`main`.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

from formation_msgs_py import names
from formation_msgs_py.obstacles import (
    ObstacleError,
    ObstacleUpdate,
    add_update,
    delete_all_update,
    delete_update,
    obstacle_name,
    split_name,
)
from formation_msgs_py.status import PlannerStatus

PROG = "formation-obstacle"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, metavar="{add,move,remove,list}")
    for cmd, what in (
        ("add", "add an obstacle"),
        ("move", "give an obstacle a new shape, place or velocity"),
    ):
        a = sub.add_parser(cmd, help=what)
        a.add_argument("name", help="obstacle name, NS or NS/ID (NS: letters, digits, _ -)")
        shape = a.add_mutually_exclusive_group(required=True)
        shape.add_argument(
            "--vertices", nargs="+", type=float, metavar="X Y", help="convex polygon: x y pairs, m"
        )
        shape.add_argument(
            "--box", nargs=4, type=float, metavar=("CX", "CY", "W", "H"), help="axis-aligned box, m"
        )
        shape.add_argument("--disc", nargs=3, type=float, metavar=("CX", "CY", "R"), help="disc, m")
        a.add_argument(
            "--velocity", nargs=2, type=float, default=(0.0, 0.0), metavar=("VX", "VY"), help="m/s"
        )
        a.add_argument("--lifetime", type=float, default=0.0, help="drop it after this long, s (0: never)")
        a.add_argument("--label", default="", help="a label for messages and plots")
    r = sub.add_parser("remove", help="remove an obstacle (or every live one)")
    g = r.add_mutually_exclusive_group(required=True)
    g.add_argument("name", nargs="?", help="obstacle name, NS or NS/ID")
    g.add_argument("--all", action="store_true", help="every live obstacle (never the scenario file's)")
    sub.add_parser("list", help="print the obstacles the planner plans around")
    for s in sub.choices.values():
        s.add_argument(
            "--timeout", type=float, default=10.0, help="seconds to wait for the planner (default 10)"
        )
    return p


_NS_OK = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-")


def _checked_name(name: str) -> str:
    ns, mid = split_name(name)
    if not set(ns) <= _NS_OK:
        raise ObstacleError(f"obstacle namespace must be letters, digits, _ or -, got {ns!r}")
    return obstacle_name(ns, mid)


def update_from_args(args: argparse.Namespace, stamp_ns: int) -> ObstacleUpdate | None:
    """The update the command line describes (None for ``list``); raises ObstacleError."""
    if args.command == "list":
        return None
    if args.command == "remove":
        return delete_all_update("") if args.all else delete_update(_checked_name(args.name))
    name = _checked_name(args.name)
    if args.vertices is not None:
        v = list(args.vertices)
        if len(v) % 2:
            raise ObstacleError(f"--vertices takes x y pairs, got {len(v)} numbers", name)
        return add_update(
            name,
            vertices=[(v[i], v[i + 1]) for i in range(0, len(v), 2)],
            velocity=args.velocity,
            stamp_ns=stamp_ns,
            lifetime_s=args.lifetime,
            label=args.label,
        )
    if args.box is not None:
        cx, cy, w, h = args.box
        if not (w > 0 and h > 0):
            raise ObstacleError(f"--box width and height must be > 0 m, got {w:g} {h:g}", name)
        verts = [
            (cx - w / 2, cy - h / 2),
            (cx + w / 2, cy - h / 2),
            (cx + w / 2, cy + h / 2),
            (cx - w / 2, cy + h / 2),
        ]
        return add_update(
            name,
            vertices=verts,
            velocity=args.velocity,
            stamp_ns=stamp_ns,
            lifetime_s=args.lifetime,
            label=args.label,
        )
    cx, cy, r = args.disc
    return add_update(
        name,
        disc=(cx, cy, r),
        velocity=args.velocity,
        stamp_ns=stamp_ns,
        lifetime_s=args.lifetime,
        label=args.label,
    )


class ObstacleSender:
    """Publishes obstacle updates and watches the status for the planner's answer (owns its
    publisher and subscription on ``node``)."""

    def __init__(self, node: Any) -> None:
        from std_msgs.msg import String
        from visualization_msgs.msg import MarkerArray

        from formation_msgs_py.qos import profile

        self.node = node
        self._pub = node.create_publisher(
            MarkerArray, names.relative(names.OBSTACLES_TOPIC), profile(names.OBSTACLES_QOS)
        )
        self._cond = threading.Condition()
        self.status: PlannerStatus | None = None
        node.create_subscription(
            String,
            names.relative(names.STATUS_TOPIC),
            self._on_status,
            profile(names.subscription_qos(names.STATUS_QOS)),
        )

    def _on_status(self, msg: Any) -> None:
        try:
            st = PlannerStatus.from_json(msg.data)
        except (ValueError, KeyError, TypeError):
            return
        with self._cond:
            self.status = st
            self._cond.notify_all()

    def wait_status(self, pred: Callable[[PlannerStatus], bool], timeout: float) -> PlannerStatus | None:
        end = time.monotonic() + timeout
        with self._cond:
            while True:
                if self.status is not None and pred(self.status):
                    return self.status
                left = end - time.monotonic()
                if left <= 0:
                    return None
                self._cond.wait(min(left, 0.1))

    def wait_planner(self, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self._pub.get_subscription_count() > 0:
                return True
            time.sleep(0.05)
        return False

    def send(self, update: ObstacleUpdate, before: PlannerStatus, timeout: float) -> tuple[bool | None, str]:
        """Publish ``update`` and wait for the planner: ``(True, what)``, ``(False, reason)`` or
        ``(None, why)`` when it did not answer within ``timeout``."""
        from formation_msgs_py.convert import obstacles_to_msg

        w0 = before.world or {}
        rejected0 = int(w0.get("rejected", 0))
        revision0 = int(w0.get("revision", 0))
        name = update.name
        stamp = update.stamp_ns * 1e-9

        def refused(st: PlannerStatus) -> str | None:
            w = st.world or {}
            rj = w.get("last_rejection") or {}
            if int(w.get("rejected", 0)) > rejected0 and rj.get("name") == name:
                return str(rj.get("reason"))
            return None

        def answered(st: PlannerStatus) -> bool:
            w = st.world or {}
            live = w.get("live") or {}
            if refused(st) is not None:
                return True
            if update.action.value == "add":
                o = live.get(name)
                return o is not None and abs(float(o.get("stamp", 0.0)) - stamp) < 1e-5
            if update.action.value == "delete":
                return name not in live and int(w.get("revision", 0)) > revision0
            return not any(k.startswith(f"{update.ns}/") or not update.ns for k in live)

        self._pub.publish(obstacles_to_msg([update]))
        st = self.wait_status(answered, timeout)
        if st is None:
            return None, f"the planner did not answer within {timeout:g} s (see /formation/status)"
        why = refused(st)
        if why is not None:
            return False, f"refused: {why}"
        w = st.world or {}
        return (
            True,
            f"done: the planner plans around {w.get('obstacles')} obstacle(s), "
            f"live {sorted(w.get('live') or {})}",
        )


def format_world(st: PlannerStatus) -> str:
    w = st.world or {}
    lines = [f"{w.get('obstacles', 0)} obstacle(s): {w.get('static', 0)} from the scenario file, live:"]
    for k, o in (w.get("live") or {}).items():
        v = o.get("velocity", [0, 0])
        c = o.get("centre", [0, 0])
        label = f"  ({o['label']})" if o.get("label") else ""
        lines.append(
            f"  {k}: centre ({c[0]:.3f}, {c[1]:.3f}) m, velocity ({v[0]:.3f}, {v[1]:.3f}) m/s{label}"
        )
    if w.get("overlapping"):
        lines.append(f"robots overlapping an obstacle: {w['overlapping']}")
    if w.get("last_rejection"):
        lines.append(f"last refused: {w['last_rejection'].get('reason')}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``formation-obstacle``."""
    from formation_msgs_py.runtime import split_own_args

    raw = list(sys.argv[1:] if argv is None else argv)
    own, ros_args = split_own_args(raw)
    args = build_parser().parse_args(own)
    if not args.timeout > 0:
        print(f"{PROG}: error: --timeout must be > 0 s, got {args.timeout:g}", file=sys.stderr)
        return 2
    try:
        update_from_args(args, 1)  # every check before any ROS work
    except ObstacleError as ex:
        print(f"{PROG}: error: {ex}", file=sys.stderr)
        return 2
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    rclpy.init(args=[PROG, *ros_args])
    node = Node(names.OBSTACLE_NODE)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    try:
        sender = ObstacleSender(node)
        spinner.start()
        end = time.monotonic() + args.timeout
        before = sender.wait_status(lambda st: True, args.timeout)
        if before is None:
            print(
                f"{PROG}: no planner status on {names.STATUS_TOPIC} within {args.timeout:g} s",
                file=sys.stderr,
            )
            return 3
        if args.command == "list":
            print(format_world(before))
            return 0
        live = (before.world or {}).get("live") or {}
        if args.command in ("move", "remove") and not args.__dict__.get("all"):
            name = _checked_name(args.name)
            if name not in live:
                print(
                    f"{PROG}: no live obstacle {name} in the planner (it has {sorted(live)})", file=sys.stderr
                )
                return 1
        if not sender.wait_planner(max(0.0, end - time.monotonic())):
            print(f"{PROG}: no planner subscribed to {names.OBSTACLES_TOPIC}", file=sys.stderr)
            return 3
        update = update_from_args(args, int(node.get_clock().now().nanoseconds))
        assert update is not None
        print(
            f"{PROG}: sending {update.action.value} {update.name if update.ns else '(every live obstacle)'}"
        )
        ok, msg = sender.send(update, before, max(0.1, end - time.monotonic()))
        print(f"{PROG}: {msg}")
        return 0 if ok else (1 if ok is False else 3)
    except KeyboardInterrupt:
        return 130
    finally:
        executor.shutdown(timeout_sec=1.0)
        if spinner.is_alive():
            spinner.join(timeout=2.0)
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
