"""Faults in the running lab, each with what a user would expect. Separate processes: two simulators
(jetbot2 has its own, so its pose stream can be cut alone), the planner and three drivers.

The tests run in order on one lab: malformed goals while the robots drive; one robot's pose stream
stops (its driver stops, the others hold) and comes back (planning resumes); the planner dies (every
driver stops within its plan timeout). The drivers publish ``TwistStamped`` here, so that latencies are
measured with the drivers' own stamps, not with arrival times in this (possibly starved) test process.
"""

from __future__ import annotations

import json
import signal
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import pytest

from formation_msgs_py import names
from formation_msgs_py.convert import stamp_to_seconds
from formation_msgs_py.status import PlannerState, PlannerStatus

from .conftest import SEED4, Probe, Procs, script, wait_until

pytestmark = pytest.mark.ros

pytest.importorskip("geometry_msgs.msg")
from geometry_msgs.msg import PoseStamped, TwistStamped  # noqa: E402
from std_msgs.msg import String  # noqa: E402

IDS = ("jetbot1", "jetbot2", "jetbot3")
GOOD = {"slots": {"jetbot1": [-2.5, 0.41], "jetbot2": [-2.5, -0.14], "jetbot3": [-3.0, 0.14]}, "id": "good"}
PLAN_TIMEOUT = 1.5  # the driver's default, s
STAMPED = ["-p", "cmd_vel_stamped:=true"]


@dataclass
class Lab:
    procs: Procs
    probe: Probe
    status: list[tuple[float, Any]]
    cmds: dict[str, list[tuple[float, Any]]]
    driver: dict[str, list[tuple[float, Any]]]
    truth: dict[str, list[tuple[float, Any]]]
    goal_pub: Any

    def last_status(self) -> PlannerStatus:
        with self.probe.lock:
            return PlannerStatus.from_json(self.status[-1][1].data)

    def moving(self, rid: str, since: float) -> list[float]:
        """Stamps (ROS time, s) of ``rid``'s non-zero commands stamped at or after ``since``."""
        with self.probe.lock:
            msgs = [m for _, m in self.cmds[rid]]
        return [
            stamp_to_seconds(m.header.stamp)
            for m in msgs
            if stamp_to_seconds(m.header.stamp) >= since
            and (abs(m.twist.linear.x) > 1e-3 or abs(m.twist.angular.z) > 1e-3)
        ]

    def all_moving(self, within: float = 0.5) -> bool:
        since = self.probe.now() - within
        return all(self.moving(r, since) for r in IDS)

    def last_cmd(self, rid: str) -> tuple[float, float]:
        with self.probe.lock:
            m = self.cmds[rid][-1][1]
        return m.twist.linear.x, m.twist.angular.z

    def driver_reason(self, rid: str) -> str | None:
        with self.probe.lock:
            return json.loads(self.driver[rid][-1][1].data)["reason"] if self.driver[rid] else "none yet"

    def position(self, rid: str) -> tuple[float, float]:
        with self.probe.lock:
            p = self.truth[rid][-1][1].pose.position
        return p.x, p.y

    def position_at(self, rid: str, t: float) -> tuple[float, float] | None:
        """``rid``'s true position in the first pose stamped at or after ``t`` (None: none yet). The
        probe may lag behind some topics on a loaded machine: judge by stamps, not by arrival."""
        with self.probe.lock:
            msgs = [m for _, m in self.truth[rid]]
        for m in msgs:
            if stamp_to_seconds(m.header.stamp) >= t:
                return m.pose.position.x, m.pose.position.y
        return None

    def last_cmd_stamp(self, rid: str) -> float:
        with self.probe.lock:
            return max((stamp_to_seconds(m.header.stamp) for _, m in self.cmds[rid]), default=-1.0)

    def last_truth_stamp(self, rid: str) -> float:
        with self.probe.lock:
            return stamp_to_seconds(self.truth[rid][-1][1].header.stamp)

    def drive(self) -> None:
        """Send the good goal and wait until every robot drives towards it."""
        st = self.send_goal(json.dumps(GOOD))
        assert st.goal is not None and st.goal["id"] == "good", st.last_rejection
        wait_until(self.all_moving, 8.0, "every robot moving towards the goal")

    def send_goal(self, text: str) -> PlannerStatus:
        n = self.last_status().goals_received
        self.goal_pub.publish(String(data=text))
        return wait_until(
            lambda: (st := self.last_status()).goals_received > n and st,
            5.0,
            f"the planner's answer to {text!r}",
        )


def start_sim(procs: Procs, name: str, robots: str) -> None:
    args = ["-r", f"__node:={name}", "-p", f"scenario_file:={SEED4}", "-p", f"robots:={robots}", *STAMPED]
    procs.start(name, [script("formation-sim-node"), "--ros-args", *args])


@pytest.fixture
def lab(procs: Procs, probe: Probe) -> Iterator[Lab]:
    """A fresh lab for each test (each test stands alone: ``-k`` selects the same test it runs in
    the suite), waiting for a goal."""
    p, q = procs, probe
    status = q.collect(String, names.STATUS_TOPIC, names.STATUS_QOS)
    cmds = {r: q.collect(TwistStamped, names.cmd_vel_topic(r), names.CMD_QOS) for r in IDS}
    driver = {r: q.collect(String, names.driver_status_topic(r), names.DRIVER_STATUS_QOS) for r in IDS}
    truth = {r: q.collect(PoseStamped, names.ground_truth_topic(r), names.GROUND_TRUTH_QOS) for r in IDS}
    goal_pub = q.publisher(String, names.GOAL_TOPIC, names.GOAL_QOS)
    start_sim(p, "sim_a", "[jetbot1, jetbot3]")
    start_sim(p, "sim_b", "[jetbot2]")
    p.start("planner", [script("formation-planner"), "--ros-args", "-p", f"scenario_file:={SEED4}"])
    for r in IDS:
        p.start(f"driver_{r}", [script("jetbot-driver"), "--ros-args", "-r", f"__ns:=/{r}", *STAMPED])
    lab = Lab(p, q, status, cmds, driver, truth, goal_pub)
    wait_until(lambda: status and lab.last_status().state is PlannerState.WAITING_FOR_GOAL, 40.0, "the lab")
    wait_until(lambda: all(driver[r] for r in IDS) and goal_pub.get_subscription_count() > 0, 10.0, "drivers")
    wait_until(lambda: all(truth[r] for r in IDS), 20.0, "every robot's ground truth at the probe")
    yield lab


MALFORMED = [
    ("{not json", "not valid JSON"),
    ('{"shape": "triangle", "centre": [-2.7, 0.2], "spacing": "wide"}', "spacing must be a number"),
    ('{"shape": "blob", "centre": [-2.7, 0.2]}', "unknown shape 'blob'"),
    ('{"slots": {"jetbot1": [NaN, 0.41]}}', "not a number"),
    ('{"slots": {"jetbot1": [-2.5, 0.41], "robot7": [0.0, 0.0]}}', "unknown robot(s) ['robot7']"),
    ('{"slots": {"jetbot1": [-1.5, 0.6]}}', "inside obstacle 2"),
    ('{"slots": {"jetbot1": [0.0, 2.0]}}', "outside the arena"),
]


def test_malformed_goals_are_rejected_and_nothing_else_changes(lab: Lab):
    lab.drive()
    for text, reason in MALFORMED:
        before = lab.last_status()
        st = lab.send_goal(text)
        assert st.last_rejection is not None and reason in st.last_rejection["reason"], (
            text,
            st.last_rejection,
        )
        assert st.goal == before.goal, "a rejected goal changed the goal in force"
        assert st.state is PlannerState.PLANNING
    wait_until(lab.all_moving, 3.0, "the robots still driving after the rejected goals")
    goal = lab.last_status().goal
    assert goal is not None and goal["id"] == "good" and goal["goals"]["jetbot1"] == [-2.5, 0.41]


def test_a_robot_losing_its_poses_stops_and_the_others_hold(lab: Lab):
    lab.drive()
    lab.procs.stop("sim_b", signal.SIGKILL)  # jetbot2's poses stop, like a robot the camera lost
    wait_until(lambda: lab.driver_reason("jetbot2") == "pose_stale", 3.0, "jetbot2's driver to stop")
    seen = lab.probe.now()
    wait_until(lambda: lab.last_cmd_stamp("jetbot2") >= seen + 0.3, 5.0, "the probe to catch up")
    cut = lab.last_truth_stamp("jetbot2")  # sim_b's last tick: its last pose carries this stamp
    late = [t - cut for t in lab.moving("jetbot2", cut)]
    assert (max(late) if late else 0.0) <= 1.0, f"jetbot2 still commanded motion {max(late):.2f} s after"
    assert lab.last_cmd("jetbot2") == (0.0, 0.0)
    st = wait_until(
        lambda: (s := lab.last_status()).state is PlannerState.HOLDING and s.stale == ("jetbot2",) and s,
        3.0,
        "the planner to hold with jetbot2 stale",
    )
    assert "obstacle at its last position" in st.reason
    # the others hold: after a short settling their commands are zero and they stay put
    time.sleep(1.0)
    t = lab.probe.now()
    held = ("jetbot1", "jetbot3")
    wait_until(
        lambda: all(lab.last_truth_stamp(r) >= t + 1.0 and lab.last_cmd_stamp(r) >= t + 1.0 for r in held),
        5.0,
        "poses and commands of the next second",
    )
    for r in held:
        before, after = lab.position_at(r, t), lab.position_at(r, t + 1.0)
        assert before is not None and after is not None
        moved = abs(after[0] - before[0]) + abs(after[1] - before[1])
        assert moved < 0.01, f"{r} moved {moved:.3f} m while holding"
        assert not lab.moving(r, t), f"{r} was commanded to move while holding"
        assert lab.driver_reason(r) is None  # following its hold plan, not stopped by a timeout
    # the pose stream comes back: planning resumes and the robots drive on
    start_sim(lab.procs, "sim_b2", "[jetbot2]")
    wait_until(lambda: lab.last_status().state is PlannerState.PLANNING, 20.0, "planning to resume")
    wait_until(lab.all_moving, 5.0, "every robot moving again")


def test_killing_the_planner_stops_every_driver_within_its_plan_timeout(lab: Lab):
    lab.drive()
    cut = lab.probe.now()
    lab.procs.stop("planner", signal.SIGKILL)
    wait_until(
        lambda: all(lab.driver_reason(r) == "plan_stale" for r in IDS),
        PLAN_TIMEOUT + 3.0,
        "every driver to stop",
    )
    seen = lab.probe.now()
    wait_until(lambda: all(lab.last_cmd_stamp(r) >= seen + 0.3 for r in IDS), 5.0, "the probe to catch up")
    for r in IDS:
        late = [t - cut for t in lab.moving(r, cut)]
        assert (max(late) if late else 0.0) <= PLAN_TIMEOUT + 0.3, f"{r} moved {max(late):.2f} s after"
        assert lab.last_cmd(r) == (0.0, 0.0)
