"""The planner node over real ROS 2 (in-process, its own context): waiting, planning, stamps, holding."""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest

from formation_msgs_py import names
from formation_msgs_py.convert import path_to_arrays, pose_to_msg, stamp_to_ns
from formation_msgs_py.status import PlannerState, PlannerStatus

from .conftest import SEED4, Probe, wait_until

pytestmark = pytest.mark.ros

pytest.importorskip("geometry_msgs.msg")
from geometry_msgs.msg import PoseStamped  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402


class PoseFeed:
    """Publishes fixed poses of chosen robots at 20 Hz, stamped now (recording the stamps sent)."""

    def __init__(self, probe: Probe, poses: dict[str, tuple[float, float, float]]) -> None:
        self.probe = probe
        self.poses = dict(poses)
        self.pubs = {
            rid: probe.publisher(PoseStamped, names.pose_topic(rid), names.POSE_QOS) for rid in poses
        }
        self.stamps: list[int] = []
        self.active = set(poses)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            ns = int(self.probe.node.get_clock().now().nanoseconds)
            self.stamps.append(ns)
            for rid in list(self.active):
                self.pubs[rid].publish(pose_to_msg(*self.poses[rid], stamp_ns=ns))
            time.sleep(0.05)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)


def statuses(msgs: list) -> list[PlannerStatus]:
    return [PlannerStatus.from_json(m.data) for _, m in list(msgs)]


def test_planner_node_waits_plans_with_pose_stamps_and_holds_for_a_stale_robot(probe: Probe):
    from rclpy.parameter import Parameter

    from formation_planner.ros.planner_node import PlannerNode
    from formation_planner.scenario import load_scenario

    scen = load_scenario(SEED4)
    status = probe.collect(String, names.STATUS_TOPIC, names.STATUS_QOS)
    markers = probe.collect(MarkerArray, names.MARKERS_TOPIC, names.MARKERS_QOS)
    plans = {rid: probe.collect(Path, names.plan_topic(rid), names.PLAN_QOS) for rid in scen.ids}
    goal_pub = probe.publisher(String, names.GOAL_TOPIC, names.GOAL_QOS)
    node = PlannerNode(
        context=probe.ctx,
        parameter_overrides=[
            Parameter("scenario_file", value=str(SEED4)),
            Parameter("pose_timeout_s", value=0.5),
        ],
    )
    probe.add(node)
    feed = None
    try:
        wait_until(lambda: len(status) >= 5, 15.0, "status messages")
        st = statuses(status)[-1]
        assert st.state is PlannerState.WAITING_FOR_POSES and st.waiting_for == scen.ids
        assert "jetbot1" in st.reason and "nothing is planned" in st.reason
        starts = {r.id: tuple(r.start) for r in scen.robots}
        feed = PoseFeed(probe, {k: v for k, v in starts.items() if k != "jetbot3"})
        wait_until(lambda: statuses(status)[-1].waiting_for == ("jetbot3",), 5.0, "only jetbot3 missing")
        feed.poses["jetbot3"] = starts["jetbot3"]
        feed.pubs["jetbot3"] = probe.publisher(PoseStamped, names.pose_topic("jetbot3"), names.POSE_QOS)
        feed.active.add("jetbot3")
        wait_until(
            lambda: statuses(status)[-1].state is PlannerState.WAITING_FOR_GOAL, 5.0, "waiting_for_goal"
        )
        assert all(not p for p in plans.values()), "plans were published before a goal"
        # a goal: every robot gets a plan made from the poses it was sent, stamped with their capture time
        wait_until(lambda: goal_pub.get_subscription_count() > 0, 5.0, "the planner's goal subscription")
        goal = {"shape": "triangle", "centre": [-2.7, 0.2], "heading": 3.14, "spacing": 0.55, "id": "tri"}
        goal_pub.publish(String(data=json.dumps(goal)))
        wait_until(lambda: all(len(p) >= 3 for p in plans.values()), 10.0, "plans for every robot")

        def seen() -> set[str]:
            return {s.replan["status"] for s in statuses(status) if s.replan is not None}

        # the solver process answers within the deadline (until its imports are done, and whenever it is
        # late on this loaded machine, the reactive mode's plan goes out instead: every replan publishes)
        wait_until(
            lambda: (
                seen() & {"optimal", "feasible_within_limit"} and statuses(status)[-1].solve_ms["count"] >= 3
            ),
            40.0,
            "a solver plan, and three replans",
        )
        st = statuses(status)[-1]
        assert st.goal is not None and st.goal["id"] == "tri" and st.goal["kind"] == "shape"
        assert "infeasible" not in seen()  # nothing ever forced every robot to hold
        assert st.solve_ms["count"] >= 3 and st.solve_ms["median"] > 0
        # every replan is counted by its outcome, and late answers as deadline misses
        assert sum(v for k, v in st.outcomes.items() if k != "deadline_miss") == st.solve_ms["count"]
        assert st.outcomes.get("reactive", 0) >= st.outcomes["deadline_miss"]
        sent = set(feed.stamps)
        dt_ns = round(scen.planner.milp.dt * 1e9)
        for rid in scen.ids:
            firsts = [stamp_to_ns(m.header.stamp) for _, m in list(plans[rid])]
            # a new plan starts at the stamp of the pose it was made from; a fallback (the previous plan
            # trimmed by whole steps) keeps that plan's stamps exactly
            assert any(t0 in sent for t0 in firsts), "no plan t0 is the stamp of a pose it was made from"
            for t0 in firsts:
                assert any(t0 >= s and (t0 - s) % dt_ns == 0 for s in sent), (
                    f"plan t0 {t0} is off every pose grid"
                )
            dt, horizon = scen.planner.milp.dt, scen.planner.milp.horizon
            for _, msg in list(plans[rid]):
                t0 = stamp_to_ns(msg.header.stamp)
                assert stamp_to_ns(msg.poses[0].header.stamp) == t0
                times, states, _ = path_to_arrays(msg)
                assert np.diff(times) == pytest.approx(dt, abs=1e-6) and len(times) == horizon + 1  # every dt
                if t0 in sent:  # made from the poses sent: it starts where the robot is
                    assert states[0, :2] == pytest.approx(starts[rid][:2], abs=1e-9)
        want = {"arena", "obstacles", "goals", "plans", "labels"}
        wait_until(lambda: markers and want <= {m.ns for m in markers[-1][1].markers}, 3.0, f"markers {want}")
        # jetbot3 falls silent: held as an obstacle, the others hold, every plan at rest
        feed.active.discard("jetbot3")
        cut_s = feed.stamps[-1] * 1e-9  # jetbot3's last pose is stamped no later than this (ROS time)

        def first_hold() -> PlannerStatus | None:
            return next(
                (
                    s
                    for s in statuses(status)
                    if s.stamp > cut_s and s.state is PlannerState.HOLDING and s.stale == ("jetbot3",)
                ),
                None,
            )

        st = wait_until(first_hold, 3.0, "holding with jetbot3 stale")
        # judged by the node's own status stamp, not by when this test's thread got to look
        assert st.stamp - cut_s < 0.5 + 1.0 and "obstacle" in st.reason
        n = len(plans["jetbot1"])
        wait_until(lambda: len(plans["jetbot1"]) > n + 2, 3.0, "hold plans")
        for rid in scen.ids:
            _, states, inputs = path_to_arrays(plans[rid][-1][1])
            assert np.allclose(states, states[0], atol=1e-9) and np.allclose(inputs, 0.0, atol=1e-6)
        _, s3, _ = path_to_arrays(plans["jetbot3"][-1][1])
        assert s3[0, :2] == pytest.approx(starts["jetbot3"][:2])
    finally:
        if feed is not None:
            feed.close()
        node.on_shutdown()


def test_planner_node_runs_ccilq_when_asked(probe: Probe):
    """``-p planner:=ccilq``: the same node, topics and plans, from the CCILQ games planner."""
    from rclpy.parameter import Parameter

    from formation_planner.ros.planner_node import PlannerNode
    from formation_planner.scenario import load_scenario

    scen = load_scenario(SEED4)
    status = probe.collect(String, names.STATUS_TOPIC, names.STATUS_QOS)
    plans = {rid: probe.collect(Path, names.plan_topic(rid), names.PLAN_QOS) for rid in scen.ids}
    goal_pub = probe.publisher(String, names.GOAL_TOPIC, names.GOAL_QOS)
    node = PlannerNode(
        context=probe.ctx,
        parameter_overrides=[
            Parameter("scenario_file", value=str(SEED4)),
            Parameter("planner", value="ccilq"),
        ],
    )
    probe.add(node)
    feed = PoseFeed(probe, {r.id: tuple(r.start) for r in scen.robots})
    try:
        wait_until(
            lambda: status and statuses(status)[-1].state is PlannerState.WAITING_FOR_GOAL,
            15.0,
            "waiting_for_goal",
        )
        wait_until(lambda: goal_pub.get_subscription_count() > 0, 5.0, "the planner's goal subscription")
        goal_pub.publish(String(data=json.dumps({"slots": {r.id: list(r.goal) for r in scen.robots}})))
        wait_until(lambda: all(len(p) >= 3 for p in plans.values()), 20.0, "plans for every robot")
        raw = json.loads(status[-1][1].data)
        assert raw["planner"] == "ccilq"
        wait_until(
            lambda: any(
                s.replan is not None and s.replan["status"] in ("optimal", "feasible_within_limit")
                for s in statuses(status)
            ),
            40.0,
            "a CCILQ plan (after the cold solve)",
        )
        dt, horizon = scen.planner.ccilq.dt, scen.planner.ccilq.horizon
        for _, msg in list(plans["jetbot1"]):
            times, _, _ = path_to_arrays(msg)
            assert np.diff(times) == pytest.approx(dt, abs=1e-6) and len(times) == horizon + 1
        # The probe's poses never move, so the planner soon sees robots not following their
        # plans and holds them; a plan published before that must head for the goals (x = -2.5).
        heading = [path_to_arrays(msg)[1] for _, msg in list(plans["jetbot1"])]
        assert any(s[-1, 0] < s[0, 0] - 0.05 for s in heading)
    finally:
        feed.close()
        node.on_shutdown()
