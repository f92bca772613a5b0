"""formation-record from the simulator, and a recorded bag (test/data) replayed into the planner node."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from formation_msgs_py import names
from formation_msgs_py.convert import path_to_arrays, stamp_to_ns
from formation_msgs_py.status import PlannerState, PlannerStatus
from formation_planner.plan import Plan
from formation_planner.ros.bag import read_messages, topic_counts
from formation_planner.safety import check_plan
from formation_planner.scenario import load_scenario

from .conftest import REPO, SEED4, Probe, Procs, script, wait_until

pytestmark = pytest.mark.ros

pytest.importorskip("nav_msgs.msg")
from nav_msgs.msg import Path as PathMsg  # noqa: E402
from std_msgs.msg import String  # noqa: E402

BAG = REPO / "test" / "data" / "replay_poses.mcap"


def test_record_from_the_simulator_and_stop_on_sigint(procs: Procs, tmp_path: Path):
    out = tmp_path / "rec.mcap"
    procs.start("sim", [script("formation-sim-node"), "--ros-args", "-p", f"scenario_file:={SEED4}"])
    procs.start(
        "rec",
        [
            script("formation-record"),
            "--out",
            str(out),
            "--topics",
            "/jetbot1/pose",
            "/jetbot2/ground_truth",
            "/never/offered",
        ],
    )
    wait_until(lambda: "recording 3 topics" in procs.log("rec"), 20.0, "the recorder")
    time.sleep(3.0)
    assert procs.stop("rec", signal.SIGINT) == 0
    counts = topic_counts(out)  # readable: the metadata was written on SIGINT
    n = counts[("/jetbot1/pose", names.POSE_TYPE)]
    assert 30 <= n <= 120  # ~30 Hz for the time both were up
    assert counts[("/jetbot2/ground_truth", names.POSE_TYPE)] > 0
    assert "never offered: ['/never/offered']" in procs.log("rec")
    stamps = [
        m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
        for _, _, _, m in read_messages(out, ["/jetbot1/pose"])
    ]
    assert np.all(np.diff(stamps) > 0) and np.median(np.diff(stamps)) == pytest.approx(1 / 30, abs=0.01)


def test_replayed_poses_feed_the_planner_and_its_plans_start_from_them(procs: Procs, probe: Probe):
    scen = load_scenario(SEED4)
    recorded = {i: [] for i in scen.ids}  # (stamp ns, x, y) as recorded
    for topic, _, _, m in read_messages(BAG):
        recorded[topic.split("/")[1]].append(
            (stamp_to_ns(m.header.stamp), m.pose.position.x, m.pose.position.y)
        )
    rec = {i: np.array(v, dtype=float) for i, v in recorded.items()}
    assert all(len(v) >= 60 for v in rec.values())
    status = probe.collect(String, names.STATUS_TOPIC, names.STATUS_QOS)
    plans = {rid: probe.collect(PathMsg, names.plan_topic(rid), names.PLAN_QOS) for rid in scen.ids}
    procs.start(
        "planner",
        [
            script("formation-planner"),
            "--ros-args",
            "-p",
            f"scenario_file:={SEED4}",
            "-p",
            "use_scenario_goals:=true",
        ],
    )
    wait_until(lambda: status, 30.0, "the planner")
    # the planner subscribes to every pose topic: start once they are matched (discovery under load)
    procs.start("replay", [script("formation-replay"), str(BAG), "--wait-for-subscribers", "20"])
    assert procs.procs["replay"].wait(timeout=30.0) == 0
    assert "published 279 messages" in procs.log("replay")
    wait_until(
        lambda: PlannerStatus.from_json(status[-1][1].data).state is PlannerState.HOLDING,
        3.0,
        "the planner to hold once the replayed poses end",
    )
    joint: dict[int, dict[str, PathMsg]] = {}
    for rid in scen.ids:
        for _, m in plans[rid]:
            joint.setdefault(stamp_to_ns(m.header.stamp), {})[rid] = m
    made = []  # (plan t0 ns, original stamp of the pose it started from) for replans, not holds
    for t0, by_robot in sorted(joint.items()):
        if set(by_robot) != set(scen.ids):
            continue
        states = np.stack([path_to_arrays(by_robot[r])[1] for r in scen.ids])
        if np.allclose(states, states[:, :1]):
            continue  # a hold plan (after the bag ended)
        for r, rid in enumerate(scen.ids):
            d = np.hypot(rec[rid][:, 1] - states[r, 0, 0], rec[rid][:, 2] - states[r, 0, 1])
            k = int(np.argmin(d))
            assert d[k] < 1e-9, f"{rid}'s plan does not start at a replayed pose"
            if r == 0:
                made.append((t0, int(rec[rid][k, 0])))
        plan = Plan(scen.ids, 0.0, scen.planner.milp.dt, states, np.zeros((3, states.shape[1] - 1, 2)))
        assert not check_plan(plan, scen.radii, scen.obstacles, scen.arena, scen.d_min, tol=1e-6)
        goal_d = [np.hypot(*(states[r, [0, -1], :2] - scen.goals[r]).T) for r in range(3)]
        assert all(d[-1] < d[0] for d in goal_d), "a plan does not head for the goal"
    assert len(made) >= 10, f"only {len(made)} replans from the replayed poses"
    # t0 is the (restamped) capture stamp: the same shift for every plan, so the replay kept its timing
    shifts = np.array([t0 - orig for t0, orig in made]) * 1e-9
    assert np.ptp(shifts) < 1e-6
    last = json.loads(status[-1][1].data)
    assert last["stale"] == list(scen.ids)
