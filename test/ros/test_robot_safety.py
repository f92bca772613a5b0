"""Robot-side safety on the simulated lab, each test with its own processes: a frozen or killed driver
(the simulated JetBot stops as one running ``jetbot-motors`` does), the e-stop with the planner alive
and dead, the planner's hand-over on Ctrl-C and on restart, and a robot that does not follow its plan.

Motion is judged on ``/<id>/ground_truth`` by its stamps (the simulator's clock), commands by the
drivers' own ``TwistStamped`` stamps, so that a starved test process does not distort latencies.
"""

from __future__ import annotations

import json
import math
import signal
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from formation_msgs_py import names
from formation_msgs_py.convert import path_to_arrays, stamp_to_seconds
from formation_msgs_py.status import PlannerState, PlannerStatus
from formation_planner.ros.stops import motion_stop

from .conftest import SEED4, Probe, Procs, script, wait_until

pytestmark = pytest.mark.ros

pytest.importorskip("geometry_msgs.msg")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PoseStamped, TwistStamped  # noqa: E402
from nav_msgs.msg import Path as PathMsg  # noqa: E402
from std_msgs.msg import Bool, String  # noqa: E402

IDS = ("jetbot1", "jetbot2", "jetbot3")
GOOD = {"slots": {"jetbot1": [-2.5, 0.41], "jetbot2": [-2.5, -0.14], "jetbot3": [-3.0, 0.14]}, "id": "good"}
STAMPED = ["-p", "cmd_vel_stamped:=true"]
CONTROL_PERIOD = 1 / 20.0  # the driver's default control rate
PLAN_TIMEOUT = 1.5  # the driver's default plan timeout, s


def truth_stop(msgs: list[Any], t_event: float) -> tuple[float | None, float]:
    """Seconds from ``t_event`` until the robot is still (by ground-truth stamps), metres travelled."""
    times = [stamp_to_seconds(m.header.stamp) for m in msgs]
    return motion_stop(times, [(m.pose.position.x, m.pose.position.y) for m in msgs], t_event)


# -- one robot: the driver frozen or killed -----------------------------------------------------------

ONE = """name: one
arena: {x: [-3.5, 3.5], y: [-1.5, 1.5]}
robots:
  - {id: r1, radius: 0.08, start: [2.5, 0.0, 3.1416], goal: [-2.5, 0.0]}
obstacles: []
d_min: 0.2
"""


def straight_plan(probe: Probe, x0: float, y0: float) -> PathMsg:
    """10 s towards -x at 0.25 m/s from (x0, y0), stamped from now (as the acceptance probe sends)."""
    from formation_msgs_py.convert import path_from_arrays, plan_times_ns

    n = 100
    states = np.stack([x0 - 0.025 * np.arange(n), np.full(n, y0), np.full(n, math.pi)], axis=1)
    return path_from_arrays(plan_times_ns(probe.now(), 0.1, n), states)


@pytest.mark.parametrize("how", ["SIGSTOP", "SIGKILL"])
def test_a_frozen_or_killed_driver_stops_its_simulated_robot_within_035_s_and_01_m(
    how: str, procs: Procs, probe: Probe, tmp_path: Path
):
    scen = tmp_path / "one.yaml"
    scen.write_text(ONE)
    truth = probe.collect(PoseStamped, names.ground_truth_topic("r1"), names.GROUND_TRUTH_QOS)
    plan_pub = probe.publisher(PathMsg, names.plan_topic("r1"), names.PLAN_QOS)
    procs.start("sim", [script("formation-sim-node"), "--ros-args", "-p", f"scenario_file:={scen}"])
    procs.start("driver", [script("jetbot-driver"), "--ros-args", "-r", "__ns:=/r1"])
    wait_until(lambda: truth, 20.0, "the simulator's ground truth")
    wait_until(lambda: plan_pub.get_subscription_count() > 0, 20.0, "the driver's plan subscription")
    with probe.lock:
        p = truth[-1][1].pose.position
    x0, y0 = p.x, p.y
    plan_pub.publish(straight_plan(probe, x0, y0))

    def moved() -> bool:
        with probe.lock:
            q = truth[-1][1].pose.position
        return math.hypot(q.x - x0, q.y - y0) > 0.1

    wait_until(moved, 10.0, "the robot to follow the plan")
    t_cut = probe.now()
    procs.send_signal("driver", getattr(signal, how))

    def seen_until() -> float:
        with probe.lock:
            return stamp_to_seconds(truth[-1][1].header.stamp)

    wait_until(lambda: seen_until() >= t_cut + 1.5, 20.0, "1.5 s of ground truth after the signal")
    with probe.lock:
        msgs = [m for _, m in truth]
    stop, travel = truth_stop(msgs, t_cut)
    if how == "SIGSTOP":
        procs.send_signal("driver", signal.SIGCONT)
    assert stop is not None, f"{how}: the robot never stopped"
    assert stop <= 0.35 and travel <= 0.1, f"{how}: stopped after {stop:.3f} s, {travel:.3f} m"
    assert "no cmd_vel for 0.25 s: stopped" in procs.log("sim")


# -- the lab: simulator, planner, three drivers -------------------------------------------------------


@dataclass
class Lab:
    procs: Procs
    probe: Probe
    status: list[tuple[float, Any]]
    cmds: dict[str, list[tuple[float, Any]]]
    driver: dict[str, list[tuple[float, Any]]]
    truth: dict[str, list[tuple[float, Any]]]
    plans: dict[str, list[tuple[float, Any]]]
    diags: list[tuple[float, Any]]
    goal_pub: Any
    estop_pub: Any
    planners: list[str] = field(default_factory=list)

    def last_status(self) -> PlannerStatus:
        with self.probe.lock:
            return PlannerStatus.from_json(self.status[-1][1].data)

    def moving(self, rid: str, since: float) -> list[float]:
        """Stamps of ``rid``'s non-zero commands stamped at or after ``since`` (ROS time, s)."""
        with self.probe.lock:
            msgs = [m for _, m in self.cmds[rid]]
        return [
            stamp_to_seconds(m.header.stamp)
            for m in msgs
            if stamp_to_seconds(m.header.stamp) >= since
            and (abs(m.twist.linear.x) > 1e-3 or abs(m.twist.angular.z) > 1e-3)
        ]

    def all_moving(self, within: float = 0.5, ids: tuple[str, ...] = IDS) -> bool:
        since = self.probe.now() - within
        return all(self.moving(r, since) for r in ids)

    def last_cmd_stamp(self, rid: str) -> float:
        with self.probe.lock:
            return max((stamp_to_seconds(m.header.stamp) for _, m in self.cmds[rid]), default=-1.0)

    def driver_reason(self, rid: str) -> str | None:
        with self.probe.lock:
            return json.loads(self.driver[rid][-1][1].data)["reason"] if self.driver[rid] else "none yet"

    def reasons_since(self, rid: str, t: float) -> list[str | None]:
        """Stop reasons of ``rid``'s driver statuses stamped after ``t`` (ROS time, s)."""
        with self.probe.lock:
            sts = [json.loads(m.data) for _, m in self.driver[rid]]
        return [st["reason"] for st in sts if st["stamp"] > t]

    def truth_msgs(self, rid: str) -> list[Any]:
        with self.probe.lock:
            return [m for _, m in self.truth[rid]]

    def position_at(self, rid: str, t: float) -> tuple[float, float] | None:
        for m in self.truth_msgs(rid):
            if stamp_to_seconds(m.header.stamp) >= t:
                return m.pose.position.x, m.pose.position.y
        return None

    def start_planner(self, name: str, *params: str) -> None:
        self.procs.start(
            name, [script("formation-planner"), "--ros-args", "-p", f"scenario_file:={SEED4}", *params]
        )
        self.planners.append(name)

    def send_goal(self) -> None:
        self.goal_pub.publish(String(data=json.dumps(GOOD)))
        wait_until(lambda: (self.last_status().goal or {}).get("id") == "good", 10.0, "the goal accepted")

    def catch_up(self, ids: tuple[str, ...] = IDS, ahead: float = 0.3) -> None:
        seen = self.probe.now()
        wait_until(
            lambda: all(self.last_cmd_stamp(r) >= seen + ahead for r in ids), 5.0, "the probe to catch up"
        )


@pytest.fixture
def lab(procs: Procs, probe: Probe, request: pytest.FixtureRequest) -> Iterator[Lab]:
    drivers = getattr(request, "param", IDS)
    q = probe
    lab = Lab(
        procs,
        q,
        q.collect(String, names.STATUS_TOPIC, names.STATUS_QOS),
        {r: q.collect(TwistStamped, names.cmd_vel_topic(r), names.CMD_QOS) for r in IDS},
        {r: q.collect(String, names.driver_status_topic(r), names.DRIVER_STATUS_QOS) for r in IDS},
        {r: q.collect(PoseStamped, names.ground_truth_topic(r), names.GROUND_TRUTH_QOS) for r in IDS},
        {r: q.collect(PathMsg, names.plan_topic(r), names.PLAN_QOS) for r in IDS},
        q.collect(DiagnosticArray, names.DIAGNOSTICS_TOPIC, names.DIAGNOSTICS_QOS),
        q.publisher(String, names.GOAL_TOPIC, names.GOAL_QOS),
        q.publisher(Bool, names.ESTOP_TOPIC, names.ESTOP_QOS),
    )
    lab.estop_pub.publish(Bool(data=False))  # as an operator's console would: no stop stands
    procs.start(
        "sim", [script("formation-sim-node"), "--ros-args", "-p", f"scenario_file:={SEED4}", *STAMPED]
    )
    lab.start_planner("planner")
    for r in drivers:
        procs.start(f"driver_{r}", [script("jetbot-driver"), "--ros-args", "-r", f"__ns:=/{r}", *STAMPED])
    wait_until(
        lambda: lab.status and lab.last_status().state is PlannerState.WAITING_FOR_GOAL, 40.0, "the lab"
    )
    wait_until(lambda: all(lab.driver[r] for r in drivers), 20.0, "every driver's status")
    wait_until(lambda: lab.goal_pub.get_subscription_count() > 0, 10.0, "the planner's goal subscription")
    wait_until(lambda: lab.estop_pub.get_subscription_count() >= len(drivers) + 2, 10.0, "e-stop subscribers")
    wait_until(lambda: all(lab.truth[r] for r in IDS), 20.0, "every robot's ground truth at the probe")
    yield lab


def estop_and_judge(lab: Lab) -> float:
    """Publish the stop while every robot moves; returns its time. Checks every driver commands zero
    within a loose bound and keeps it, and every robot stops."""
    wait_until(lab.all_moving, 15.0, "every robot moving")
    t_e = lab.probe.now()
    lab.estop_pub.publish(Bool(data=True))
    wait_until(
        lambda: all(lab.driver_reason(r) == "estop" for r in IDS), 10.0, "every driver stopped by the e-stop"
    )
    time.sleep(1.5)
    lab.catch_up()
    for r in IDS:
        late = [t - t_e for t in lab.moving(r, t_e)]
        assert (max(late) if late else 0.0) <= 0.5, f"{r} commanded motion {max(late):.2f} s after the e-stop"
        stop, travel = truth_stop(lab.truth_msgs(r), t_e)
        assert stop is not None and stop <= 0.5 and travel <= 0.15, f"{r}: stop {stop} s, {travel:.3f} m"
    return t_e


def test_the_estop_stops_every_robot_with_the_planner_alive_and_the_release_resumes(lab: Lab):
    lab.send_goal()
    t_e = estop_and_judge(lab)
    st = wait_until(lambda: (s := lab.last_status()).state is PlannerState.ESTOPPED and s, 3.0, "estopped")
    assert st.estop and "formation-estop --release" in st.reason
    # the planner holds: the plans it sends during the stop are at rest where the robots are
    time.sleep(0.5)
    for r in IDS:
        with lab.probe.lock:
            during = [m for _, m in lab.plans[r] if stamp_to_seconds(m.header.stamp) > t_e + 0.3]
        assert during, f"no hold plan for {r} during the stop"
        _, states, inputs = path_to_arrays(during[-1])
        assert np.allclose(states, states[:1]) and np.allclose(inputs, 0.0)
        t_hold = stamp_to_seconds(during[-1].header.stamp)
        # (the ground truth after the plan's stamp may still be on its way to the probe)
        here = wait_until(lambda r=r, t_hold=t_hold: lab.position_at(r, t_hold), 3.0, "ground truth")
        assert math.hypot(states[0, 0] - here[0], states[0, 1] - here[1]) < 0.02
    diag = wait_until(
        lambda: next(
            (
                s
                for _, m in list(lab.diags)
                for s in m.status
                if s.name == "/formation_planner" and s.level[0] == 1 and "e-stop" in s.message
            ),
            None,
        ),
        3.0,
        "the planner's WARN diagnostics with the e-stop",
    )
    assert diag.hardware_id == "formation"
    assert {kv.key: kv.value for kv in diag.values}["estop"] == "true"
    lab.estop_pub.publish(Bool(data=False))
    wait_until(lambda: lab.last_status().state is PlannerState.PLANNING, 5.0, "planning again")
    wait_until(lab.all_moving, 5.0, "every robot moving again")
    assert all(lab.driver_reason(r) is None for r in IDS)


def test_the_estop_stops_every_robot_with_the_planner_dead_and_a_restarted_planner_resumes_the_goal(lab: Lab):
    lab.send_goal()
    wait_until(lab.all_moving, 15.0, "every robot moving")
    time.sleep(1.0)  # the planner has kept the goal (it writes its state file when it takes a goal in)
    lab.procs.stop("planner", signal.SIGKILL)
    t_e = estop_and_judge(lab)  # well before the drivers' plan timeout would stop them
    assert t_e > 0
    lab.estop_pub.publish(Bool(data=False))
    # the planner is dead: released drivers stay stopped once their plan is too old
    wait_until(
        lambda: all(lab.driver_reason(r) == "plan_stale" for r in IDS), PLAN_TIMEOUT + 3.0, "plan_stale"
    )
    # a new planner resumes the goal from its state file and the robots drive on (the goal's publisher
    # is gone, as a `formation-goal` that sent it and exited: no latched goal reaches the new planner)
    lab.probe.node.destroy_publisher(lab.goal_pub)
    n = len(lab.status)
    lab.start_planner("planner2")
    wait_until(
        lambda: len(lab.status) > n and lab.last_status().goal is not None, 40.0, "the new planner's goal"
    )
    st = lab.last_status()
    assert st.goal is not None and st.goal["id"] == "good" and st.goal["source"] == "state file"
    assert st.goal["goals"] == GOOD["slots"]
    wait_until(lambda: lab.last_status().state is PlannerState.PLANNING, 20.0, "planning again")
    wait_until(lab.all_moving, 8.0, "every robot moving again")
    assert "goal restored from" in lab.procs.log("planner2")


def test_ctrl_c_on_the_planner_stops_every_robot_within_one_control_period(lab: Lab):
    lab.send_goal()
    wait_until(lab.all_moving, 15.0, "every robot moving")
    t_int = lab.probe.now()
    lab.procs.send_signal("planner", signal.SIGINT)
    assert lab.procs.procs["planner"].wait(timeout=15.0) == 0
    assert "stop plans sent" in lab.procs.log("planner")

    def stop_plan(r: str) -> Any:
        with lab.probe.lock:
            return next((m for _, m in reversed(lab.plans[r]) if len(m.poses) == 1), None)

    wait_until(lambda: all(stop_plan(r) for r in IDS), 5.0, "every robot's stop plan")
    # at once at rest (plan_finished), not after the plan timeout (plan_stale)
    wait_until(
        lambda: all("plan_finished" in lab.reasons_since(r, t_int) for r in IDS), 3.0, "drivers at rest"
    )
    lab.catch_up()
    for r in IDS:
        t_stop = stamp_to_seconds(stop_plan(r).header.stamp)
        assert t_stop - t_int <= 1.0, f"the stop plan came {t_stop - t_int:.2f} s after SIGINT"
        late = [t - t_stop for t in lab.moving(r, t_stop)]
        # the stop plan reaches the driver, which commands zero at its next tick (one control period)
        assert (max(late) if late else 0.0) <= CONTROL_PERIOD + 0.1, f"{r} moved {max(late):.3f} s after"
        stop, travel = truth_stop(lab.truth_msgs(r), t_stop)
        assert stop is not None and stop <= 0.3 and travel <= 0.1, f"{r}: stop {stop} s, {travel:.3f} m"


@pytest.mark.parametrize("lab", [("jetbot1", "jetbot3")], indirect=True)
def test_a_robot_that_does_not_follow_its_plan_is_reported_uncontrolled_with_its_velocity(lab: Lab):
    """jetbot2 has no driver: the test drives it itself, backwards (+x, away from its goal) at 0.25 m/s,
    whatever its plans say (a wheel controller gone wrong)."""
    cmd_pub = lab.probe.publisher(TwistStamped, names.cmd_vel_topic("jetbot2"), names.CMD_QOS)
    from formation_msgs_py.convert import twist_to_msg

    lab.send_goal()
    t_start = lab.probe.now()
    found = None
    end = time.monotonic() + 12.0
    while time.monotonic() < end and found is None:
        cmd_pub.publish(twist_to_msg(-0.25, 0.0, True, int(lab.probe.now() * 1e9), "base_link"))
        st = lab.last_status()
        if "jetbot2" in st.uncontrolled:
            found = st
        time.sleep(0.05)
    assert found is not None, f"jetbot2 was never reported; last status {lab.last_status().uncontrolled}"
    assert set(found.uncontrolled) == {"jetbot2"}, found.uncontrolled
    info = found.uncontrolled["jetbot2"]
    # its velocity against the ground truth's over the same window (least squares, 0.4 s)
    msgs = [
        m
        for m in lab.truth_msgs("jetbot2")
        if found.stamp - 0.45 <= stamp_to_seconds(m.header.stamp) <= found.stamp
    ]
    t = np.array([stamp_to_seconds(m.header.stamp) for m in msgs])
    xy = np.array([[m.pose.position.x, m.pose.position.y] for m in msgs])
    v_true = np.polyfit(t - t[0], xy, 1)[0]
    assert np.hypot(*(np.array(info["v"]) - v_true)) <= 0.05, (info["v"], v_true)
    assert info["v"][0] == pytest.approx(0.25, abs=0.05)  # heading pi, backwards: +x
    assert found.stamp - t_start >= 1.0  # not during the grace after the goal
    diag = wait_until(
        lambda: next(
            (s for _, m in list(lab.diags) for s in m.status
             if s.name == "/formation_planner" and "jetbot2" in s.message and s.level[0] == 1),
            None,
        ),
        3.0,
        "the planner's WARN naming jetbot2",
    )  # fmt: skip
    assert dict((kv.key, kv.value) for kv in diag.values)["uncontrolled"] == "[jetbot2]"
