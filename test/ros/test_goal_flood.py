"""Goals against a live simulated lab: hostile goals, a goal during motion, a flood of goals.

Separate processes (``formation-sim-node``, ``formation-planner``, three ``jetbot-driver``), like the lab.
In order, on one lab:

1. the robots drive to the scenario's goal; the first ``shape`` goal arrives during the motion (it used
   to import ``scipy.optimize`` inside the goal callback, under the lock the replan loop needs, and froze
   the planner 0.6-1.7 s): ``/formation/status`` keeps coming, no gap over 0.2 s between two status
   messages (judged by the stamps the planner writes in them, so a starved test process cannot fake a
   gap);
2. hostile goals (the two of issue 10, more named ones, raw bytes that are no valid message, and
   hypothesis-generated JSON and bytes) while the robots drive: every one is answered with a reason in
   ``last_rejection``, the goal in force stays, the planner process stays alive and keeps planning;
3. a flood of 200 goals in 2 s: the newest is in force at the end and every goal is counted as used,
   rejected or dropped (``goals_received == goals_used + goals_rejected + goals_dropped``, 200 more
   than before), the status keeps coming (no gap over 0.5 s) and the robots drive to the newest goal.
"""

from __future__ import annotations

import itertools
import json
import struct
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from formation_msgs_py import names
from formation_msgs_py.convert import stamp_to_seconds
from formation_msgs_py.status import PlannerState, PlannerStatus

from .conftest import SEED4, Probe, Procs, script, wait_until

pytestmark = pytest.mark.ros

pytest.importorskip("geometry_msgs.msg")
from geometry_msgs.msg import TwistStamped  # noqa: E402
from std_msgs.msg import String  # noqa: E402

IDS = ("jetbot1", "jetbot2", "jetbot3")
SCENARIO_GOALS = {"jetbot1": [-2.5, 0.41], "jetbot2": [-2.5, -0.14], "jetbot3": [-3.0, 0.14]}
MAX_GAP_S = 0.2
#: The probe's status queue: deep, so that a busy test process loses no status message.
STATUS_PROBE_QOS = names.QosSettings(depth=500, reliable=True, transient_local=False)


@dataclass
class Lab:
    procs: Procs
    probe: Probe
    status: list[tuple[float, Any]]
    cmds: dict[str, list[tuple[float, Any]]]
    goal_pub: Any

    def statuses(self, since: float = -1e18) -> list[PlannerStatus]:
        """Status messages stamped at or after ``since`` (ROS time, s), in order."""
        with self.probe.lock:
            msgs = [m for _, m in self.status]
        out = [PlannerStatus.from_json(m.data) for m in msgs]
        return [s for s in out if s.stamp >= since]

    def last(self) -> PlannerStatus:
        return self.statuses()[-1]

    def alive(self) -> bool:
        return self.procs.procs["planner"].poll() is None

    def moving(self, within: float = 0.5) -> bool:
        since = self.probe.now() - within
        with self.probe.lock:
            recent = {
                r: [m for _, m in self.cmds[r] if stamp_to_seconds(m.header.stamp) >= since] for r in IDS
            }
        return all(
            any(abs(m.twist.linear.x) > 1e-3 or abs(m.twist.angular.z) > 1e-3 for m in v)
            for v in recent.values()
        )

    def answer(self, publish: Any, count: int = 1, timeout: float = 10.0) -> PlannerStatus:
        """Publish, then the first status that has handled ``count`` more goals."""
        n = self.last().goals_received
        publish()
        return wait_until(
            lambda: (s := self.last()).goals_received >= n + count and s, timeout, "the planner's answer"
        )

    def send(self, text: str) -> PlannerStatus:
        return self.answer(lambda: self.goal_pub.publish(String(data=text)))

    def send_raw(self, data: bytes) -> PlannerStatus:
        return self.answer(lambda: self.goal_pub.publish(data))


def stamp_gaps(sts: list[PlannerStatus]) -> list[float]:
    stamps = [s.stamp for s in sts]
    return [b - a for a, b in itertools.pairwise(stamps)]


def cdr(body: bytes) -> bytes:
    return b"\x00\x01\x00\x00" + struct.pack("<I", len(body) + 1) + body + b"\x00"


@pytest.fixture(scope="module")
def lab(module_procs: Procs, module_probe: Probe) -> Iterator[Lab]:
    p, q = module_procs, module_probe
    status = q.collect(String, names.STATUS_TOPIC, STATUS_PROBE_QOS)
    cmds = {r: q.collect(TwistStamped, names.cmd_vel_topic(r), names.CMD_QOS) for r in IDS}
    goal_pub = q.publisher(String, names.GOAL_TOPIC, names.GOAL_QOS)
    stamped = ["-p", "cmd_vel_stamped:=true"]
    p.start("sim", [script("formation-sim-node"), "--ros-args", "-p", f"scenario_file:={SEED4}", *stamped])
    p.start("planner", [script("formation-planner"), "--ros-args", "-p", f"scenario_file:={SEED4}"])
    for r in IDS:
        p.start(f"driver_{r}", [script("jetbot-driver"), "--ros-args", "-r", f"__ns:=/{r}", *stamped])
    lab = Lab(p, q, status, cmds, goal_pub)
    wait_until(lambda: status and lab.last().state is PlannerState.WAITING_FOR_GOAL, 60.0, "the lab")
    wait_until(lambda: goal_pub.get_subscription_count() > 0, 10.0, "the planner's goal subscription")
    yield lab
    assert lab.alive(), "the planner died:\n" + p.log("planner")[-3000:]
    assert "Traceback" not in p.log("planner"), p.log("planner")[-3000:]


def test_a_goal_during_motion_never_stalls_the_control_loop(lab: Lab):
    st_ = lab.send(json.dumps({"slots": SCENARIO_GOALS, "id": "start"}))
    assert st_.goal is not None and st_.goal["id"] == "start", st_.last_rejection
    wait_until(lambda: lab.moving() and lab.last().state is PlannerState.PLANNING, 15.0, "the robots moving")
    time.sleep(3.0)
    t_sent = lab.probe.now()
    before = stamp_gaps(lab.statuses(since=t_sent - 2.0))
    # without a goal the loop must keep its period, or the test cannot tell what a goal does to it
    assert before and max(before) <= MAX_GAP_S, (
        f"the control loop already pauses {max(before or [0]):.3f} s between status messages with no goal "
        f"arriving ({len(before)} gaps in 2 s): the machine is too loaded to judge"
    )
    # the planner's first shape goal: the triangle of the scenario's goal formation
    shape = {"shape": "triangle", "centre": [-2.7, 0.14], "heading": 3.1416, "spacing": 0.55, "id": "tri"}
    st_ = lab.send(json.dumps(shape))
    assert st_.goal is not None and st_.goal["id"] == "tri" and st_.goal["kind"] == "shape", (
        st_.last_rejection
    )
    time.sleep(2.0)
    window = lab.statuses(since=t_sent - 1.0)
    gaps = stamp_gaps(window)
    print(
        f"status gaps from 1 s before to 2 s after the first shape goal: max {max(gaps):.3f} s, n {len(gaps)}"
    )
    assert len(window) >= 25, "too few status messages in 3 s"
    assert max(gaps) <= MAX_GAP_S, f"the control loop stalled {max(gaps):.3f} s around the shape goal"
    assert all(s.state is PlannerState.PLANNING for s in window[-5:])
    assert lab.moving(), "the robots stopped after the shape goal"


NAMED = [
    ("[" * 1000, "1000 levels deep"),
    ('{"slots": {"jetbot1": [' + "9" * 5000 + ", 0.41]}}", "5000 characters long"),
    ('{"shape": "line", "centre": [-2.7, 0.2], "shape": "V"}', "duplicate key 'shape'"),
    ('{"shape": "line", "centre": [-2.7, 0.2], "id": "\\ud800"}', "lone surrogate U+D800"),
    ('{"shape": "line", "centre": [-2.7, 0.2], "spacing": 1e300}', "larger than the arena"),
    ('{"slots": {"jetbot1": [-2.5, 0.41]}, "id": "' + "x" * 70000 + '"}', "more than 65536"),
    ('{"shape": "line", "centre": [NaN, 0.2]}', "NaN is not a number"),
]
RAW = [
    (b"\x00\x01", "too short"),
    (b"\x00\x01\x00\x00\xff\xff\xff\x7fabc", "truncated"),
    (cdr(b'{"slots": {"jetbot1": [-2.5, 0.41]}, "id": "\xff"}'), "not UTF-8: byte 0xff"),
    (cdr(b"{}\x00{}"), "NUL byte"),
    (b"\x12\x34" + bytes(range(256)) * 4, "unknown CDR encapsulation"),
]


def check_rejected(lab: Lab, st_: PlannerStatus, goal_id: str | None, reason: str = "") -> None:
    assert st_.last_rejection is not None and st_.last_rejection["seq"] == st_.goals_received, st_
    assert reason in st_.last_rejection["reason"], st_.last_rejection
    assert st_.goal is not None and st_.goal["id"] == goal_id, "a rejected goal changed the goal in force"
    assert st_.state is not PlannerState.ERROR and lab.alive()


def test_hostile_goals_are_rejected_with_a_reason_and_the_planner_keeps_planning(lab: Lab):
    first = lab.last()
    in_force = first.goal
    assert in_force is not None and first.replan is not None
    gid = in_force["id"]
    t0 = lab.probe.now()
    earlier = next(s for s in lab.statuses(since=first.stamp - 3.0) if s.replan is not None)
    assert earlier.replan is not None
    rate_before = (first.replan["seq"] - earlier.replan["seq"]) / max(first.stamp - earlier.stamp, 1e-3)
    for text, reason in NAMED:
        check_rejected(lab, lab.send(text), gid, reason)
    for data, reason in RAW:
        check_rejected(lab, lab.send_raw(data), gid, reason)
    n_json, n_bytes = fuzz_json(lab, gid), fuzz_bytes(lab, gid)
    window = lab.statuses(since=t0)
    st_ = window[-1]
    assert st_.goals_received == st_.goals_used + st_.goals_rejected + st_.goals_dropped
    # alive and still planning: replans went on at (at least half) the rate they had before the
    # barrage, and the robots drove on
    assert lab.alive() and st_.state in (PlannerState.PLANNING, PlannerState.GOAL_REACHED), st_.reason
    assert st_.replan is not None and first.replan is not None
    rate = (st_.replan["seq"] - first.replan["seq"]) / (st_.stamp - first.stamp)
    assert rate >= 0.5 * rate_before, (
        f"replans at {rate:.1f} Hz during the barrage, {rate_before:.1f} Hz before"
    )
    progress = sum(first.goal_errors_m.values()) - sum(st_.goal_errors_m.values())
    assert progress > 0.3 or max(st_.goal_errors_m.values()) < 0.05, (first.goal_errors_m, st_.goal_errors_m)
    print(
        f"hostile goals: {len(NAMED)} named texts, {len(RAW)} named raw messages, {n_json} hypothesis JSON "
        f"values, {n_bytes} hypothesis byte strings (each sent raw and as a String's CDR); "
        f"{st_.goals_rejected} rejected of {st_.goals_received} received; "
        f"max status gap meanwhile {max(stamp_gaps(window)):.3f} s; replans {rate:.1f} Hz "
        f"({rate_before:.1f} Hz before)"
    )


json_value = st.recursive(
    st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=10),
    lambda c: (
        st.lists(c, max_size=4)
        | st.dictionaries(
            st.sampled_from(["shape", "slots", "centre", "id", "x"]) | st.text(max_size=5), c, max_size=4
        )
    ),
    max_leaves=20,
)
LIVE = settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck), derandomize=False)


def fuzz_json(lab: Lab, gid: str) -> int:
    """Hypothesis-generated JSON values as goals; returns how many were sent."""
    count = [0]

    @LIVE
    @given(json_value)
    def one(value: Any) -> None:
        count[0] += 1
        text = json.dumps(value)
        st_ = lab.send(text)
        if st_.last_rejection is not None and st_.last_rejection["seq"] == st_.goals_received:
            assert st_.last_rejection["reason"] and lab.alive()
        else:  # accepted: only a well-formed goal could be (then put the goal in force back)
            assert st_.goal is not None and st_.goal["seq"] == st_.goals_received
            lab.send(json.dumps({"slots": SCENARIO_GOALS, "id": gid}))

    one()
    return count[0]


def fuzz_bytes(lab: Lab, gid: str) -> int:
    """Hypothesis-generated bytes as raw messages and as a String's text; returns how many."""
    count = [0]

    @LIVE
    @given(st.binary(min_size=1, max_size=300))
    def one(data: bytes) -> None:
        count[0] += 1
        for message in (data, cdr(data)):
            check_rejected(lab, lab.send_raw(message), gid)

    one()
    return count[0]


def test_a_flood_of_200_goals_in_2_s_ends_with_the_newest_in_force_and_every_goal_counted(lab: Lab):
    before = lab.last()
    assert lab.alive() and before.state in (PlannerState.PLANNING, PlannerState.GOAL_REACHED), before.reason
    t0 = lab.probe.now()
    quiet = stamp_gaps(lab.statuses(since=t0 - 2.0))
    assert quiet and max(quiet) <= MAX_GAP_S, (
        f"the control loop already pauses {max(quiet or [0]):.3f} s between status messages before the "
        "flood: the machine is too loaded to judge"
    )
    shifted = {k: [round(v[0] + 0.2, 6), v[1]] for k, v in SCENARIO_GOALS.items()}
    goals = [
        json.dumps({"slots": shifted if k % 2 else SCENARIO_GOALS, "id": f"flood-{k}"}) for k in range(200)
    ]
    start = time.monotonic()
    for k, text in enumerate(goals):
        lab.goal_pub.publish(String(data=text))
        delay = start + (k + 1) * 0.01 - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    sent_in = time.monotonic() - start
    st_ = wait_until(
        lambda: (s := lab.last()).goals_received >= before.goals_received + 200 and s,
        15.0,
        "every flood goal handled",
    )
    assert st_.goals_received == before.goals_received + 200
    assert st_.goal is not None and st_.goal["id"] == "flood-199", st_.goal
    assert st_.goal["goals"] == shifted
    used = st_.goals_used - before.goals_used
    dropped = st_.goals_dropped - before.goals_dropped
    rejected = st_.goals_rejected - before.goals_rejected
    assert rejected == 0 and used >= 1 and used + dropped == 200, (used, dropped, rejected)
    time.sleep(1.0)
    window = lab.statuses(since=t0)
    print(
        f"flood: 200 goals in {sent_in:.2f} s: {used} used, {dropped} dropped (newest wins), "
        f"{rejected} rejected; max status gap {max(stamp_gaps(window)):.3f} s"
    )
    # the flood must not stall the loop either; the bound is looser than MAX_GAP_S because 200 messages
    # in 2 s load the 2-core test machine on top of the solves (the drivers stop after 1.5 s of no plan)
    assert max(stamp_gaps(window)) <= 2.5 * MAX_GAP_S
    # the robots drive on to the newest goal (0.2 m from the other one: on a fast machine they may be
    # there already) and reach it
    st_ = wait_until(
        lambda: (s := lab.last()).state is PlannerState.GOAL_REACHED and s.goal is not None and s,
        30.0,
        "the newest goal reached",
    )
    assert st_.goal is not None and st_.goal["id"] == "flood-199"
