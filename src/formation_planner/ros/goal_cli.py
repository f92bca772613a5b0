"""``formation-goal``: send a goal formation to the planner and report whether it was accepted.

Usage::

    formation-goal --shape triangle --centre -2.7 0.2 --heading 3.14 --spacing 0.55
    formation-goal --slot jetbot1 -2.5 0.41 --slot jetbot2 -2.5 -0.14 --slot jetbot3 -3.0 0.14
    formation-goal --scenario config/scenarios/seed_4.yaml        # the scenario file's goals
    formation-goal --json '{"shape": "line", "centre": [0, 0]}'
    formation-goal ... --ros-args -r __ns:=/lab                    # ROS arguments last

The goal is published on ``/formation/goal`` as ``std_msgs/String`` JSON (the wire form of
:mod:`formation_msgs_py.goal`) once the planner subscribes, tagged with an ``id``; the command then
waits for ``/formation/status`` to show the goal accepted (or rejected, with the reason).

Exit status: 0 accepted, 1 rejected, 2 bad arguments, 3 no planner answered within ``--timeout``.

Entry point: :func:`main`.
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time
from typing import Any

from formation_msgs_py import names
from formation_msgs_py.goal import GoalError, GoalRequest, goal_from_mapping, parse_goal
from formation_msgs_py.status import PlannerStatus

PROG = "formation-goal"


class GoalSender:
    """Publishes goals and watches the status for their answer (owns subscriptions on ``node``)."""

    def __init__(self, node: Any) -> None:
        from std_msgs.msg import String

        from formation_msgs_py.qos import profile

        self.node = node
        self._pub = node.create_publisher(String, names.relative(names.GOAL_TOPIC), profile(names.GOAL_QOS))
        self._cond = threading.Condition()
        self.status: PlannerStatus | None = None
        self.count = 0
        node.create_subscription(
            String,
            names.relative(names.STATUS_TOPIC),
            self._on_status,
            profile(names.subscription_qos(names.STATUS_QOS)),
        )

    def _on_status(self, msg: Any) -> None:
        try:
            st = PlannerStatus.from_json(msg.data)
        except (ValueError, KeyError):
            return
        with self._cond:
            self.status = st
            self.count += 1
            self._cond.notify_all()

    def wait_status(self, pred: Any, timeout: float) -> PlannerStatus | None:
        """The first status (received from now on, or the newest) for which ``pred`` holds, or None."""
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
        """True once a planner subscribes to the goal topic."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self._pub.get_subscription_count() > 0:
                return True
            time.sleep(0.05)
        return False

    def send(self, req: GoalRequest, timeout: float = 10.0, resend_s: float = 2.0) -> tuple[bool | None, str]:
        """Publish ``req`` and wait for its answer: ``(True, summary)``, ``(False, reason)`` or
        ``(None, why)`` when no planner answered within ``timeout``."""
        from std_msgs.msg import String

        if req.goal_id is None:
            req = goal_from_mapping({**req.to_dict(), "id": f"{PROG}-{os.getpid()}-{time.time_ns()}"})
        gid = req.goal_id
        end = time.monotonic() + timeout
        if not self.wait_planner(timeout):
            return None, f"no planner subscribed to {names.GOAL_TOPIC} within {timeout:g} s"

        def answered(st: PlannerStatus) -> bool:
            g, rj = st.goal, st.last_rejection
            return bool((g and g.get("id") == gid) or (rj and rj.get("id") == gid))

        while time.monotonic() < end:
            self._pub.publish(String(data=req.to_json()))
            st = self.wait_status(answered, min(resend_s, max(0.0, end - time.monotonic())))
            if st is not None:
                if st.goal and st.goal.get("id") == gid:
                    return True, f"accepted: goals {st.goal.get('goals')} (leader {st.goal.get('leader')})"
                assert st.last_rejection is not None
                return False, f"rejected: {st.last_rejection.get('reason')}"
        return None, f"the planner did not answer within {timeout:g} s (is it running? see /formation/status)"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--shape", help="named shape: line, column, triangle, diamond, square, V")
    g.add_argument(
        "--slot", nargs=3, action="append", metavar=("ID", "X", "Y"), help="explicit goal of a robot, m"
    )
    g.add_argument("--json", help="the goal as JSON text (the wire form)")
    g.add_argument("--scenario", help="send this scenario file's goals (explicit slots)")
    p.add_argument("--centre", "--center", nargs=2, type=float, metavar=("X", "Y"), help="shape centre, m")
    p.add_argument(
        "--heading", type=float, help="direction the shape faces, rad (default: direction of travel)"
    )
    p.add_argument("--spacing", type=float, help="distance between neighbouring slots, m (default 0.55)")
    p.add_argument("--leader", help="formation leader (default: the current one)")
    p.add_argument("--id", help="tag echoed in the status (default: generated)")
    p.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for the planner (default 10)")
    return p


def request_from_args(args: argparse.Namespace) -> GoalRequest:
    """The goal the command line describes (raises GoalError or FormationError)."""
    if args.json is not None:
        req = parse_goal(args.json)
        d = req.to_dict()
    elif args.scenario is not None:
        from ..scenario import load_scenario
        from .goals import scenario_goal

        d = scenario_goal(load_scenario(args.scenario)).to_dict()
    elif args.slot:
        slots: dict[str, list[float]] = {}
        for rid, x, y in args.slot:
            try:
                slots[rid] = [float(x), float(y)]
            except ValueError:
                raise GoalError(f"--slot {rid}: x and y must be numbers, got {x!r} {y!r}") from None
        d = {"slots": slots}
    else:
        if args.centre is None:
            raise GoalError("--shape needs --centre X Y")
        d = {"shape": args.shape, "centre": list(args.centre)}
        if args.heading is not None:
            d["heading"] = args.heading
        if args.spacing is not None:
            d["spacing"] = args.spacing
    if args.leader is not None:
        d["leader"] = args.leader
    if args.id is not None:
        d["id"] = args.id
    return goal_from_mapping(d)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``formation-goal``."""
    from formation_msgs_py.runtime import split_own_args

    from ..exceptions import FormationError

    raw = list(sys.argv[1:] if argv is None else argv)
    own, ros_args = split_own_args(raw)
    args = build_parser().parse_args(own)
    try:
        req = request_from_args(args)
    except (GoalError, FormationError) as ex:
        print(f"{PROG}: error: {ex}", file=sys.stderr)
        return 2
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from formation_msgs_py.runtime import init_rclpy

    if not init_rclpy(PROG, [PROG, *ros_args]):
        return 2
    node = Node(names.GOAL_NODE)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    try:
        sender = GoalSender(node)
        spinner.start()
        print(f"{PROG}: sending {req.to_json()}")
        ok, msg = sender.send(req, timeout=args.timeout)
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
