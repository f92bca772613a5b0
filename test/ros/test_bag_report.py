"""Recordings (ros.bag, rosbags MCAP) and their conversion to report.json (ros.report), without DDS."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

pytest.importorskip("rclpy.serialization", reason="rclpy (the ros extra) is not installed")
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader

from formation_msgs_py import names
from formation_msgs_py.convert import plan_to_paths, pose_to_msg, string_msg
from formation_planner.outputs import run_view, write_outputs
from formation_planner.plan import Plan
from formation_planner.ros.bag import BagError, BagWriter, read_messages, topic_counts
from formation_planner.ros.report import load_run, run_result
from formation_planner.ros.settings import REPO_ROOT
from formation_planner.scenario import load_scenario
from formation_planner.sim import report_dict

SCEN = load_scenario(REPO_ROOT / "config" / "scenarios" / "seed_4.yaml")
T0 = 1_797_000_000.0
NS = 1_000_000_000


def straight(r: int, t: float) -> tuple[float, float, float]:
    """Robot r moving from a point 1 m behind its goal to the goal between T0 + 1 and T0 + 5."""
    g = SCEN.goals[r]
    f = min(max((t - T0 - 1.0) / 4.0, 0.0), 1.0)
    return g[0] + 1.0 - f, g[1], np.pi


def write_run(path, overwrite: bool = False) -> None:
    with BagWriter(path, overwrite=overwrite) as w:
        for k in range(0, 7 * 30):
            t = T0 + k / 30.0
            for r, rid in enumerate(SCEN.ids):
                msg = pose_to_msg(*straight(r, t), t=t)
                w.write(names.pose_topic(rid), names.POSE_TYPE, int((t + 0.01) * NS), serialize_message(msg))
        status = {
            "schema": "formation_status/1",
            "state": "planning",
            "planner": "milp",
            "goal": {"accepted_at": T0 + 1.0, "goals": {r.id: list(r.goal) for r in SCEN.robots}},
        }
        for j, tp in enumerate((T0 + 1.5, T0 + 2.5)):
            states = np.stack([np.stack([straight(r, tp + 0.2 * i) for i in range(17)]) for r in range(3)])
            plan = Plan(SCEN.ids, tp, 0.2, states, np.zeros((3, 16, 2)))
            for rid, path_msg in plan_to_paths(plan).items():
                w.write(names.plan_topic(rid), names.PLAN_TYPE, int(tp * NS) + 1, serialize_message(path_msg))
            status["replan"] = {
                "seq": j + 1,
                "t0": tp,
                "status": "optimal",
                "solve_ms": 30.0 + j,
                "message": "",
            }
            w.write(
                names.STATUS_TOPIC,
                names.STRING_TYPE,
                int(tp * NS) + 2,
                serialize_message(string_msg(json.dumps(status))),
            )


def test_a_recording_is_readable_by_anyreader_and_refuses_overwrite(tmp_path):
    bag = tmp_path / "run.mcap"
    write_run(bag)
    with AnyReader([bag]) as r:
        topics = {c.topic: c.msgtype for c in r.connections}
    assert topics["/jetbot1/pose"] == "geometry_msgs/msg/PoseStamped"
    assert topics["/jetbot3/plan"] == "nav_msgs/msg/Path"
    assert topic_counts(bag)[("/jetbot2/pose", names.POSE_TYPE)] == 210
    with pytest.raises(BagError, match="exists"):
        BagWriter(bag)
    first = next(read_messages(bag, ["/jetbot1/pose"]))
    assert first[0] == "/jetbot1/pose" and first[3].pose.position.x == pytest.approx(SCEN.goals[0][0] + 1.0)


def test_report_from_the_recorded_poses(tmp_path):
    bag = tmp_path / "run.mcap"
    write_run(bag)
    run = load_run(bag, SCEN.ids)
    res = run_result(SCEN, run, "milp", 0.2, goal_tolerance=0.03, sample_period=0.02)
    assert res.times[0] == 0.0  # time zero: the goal was accepted
    assert res.t_end == pytest.approx(6.0 - 1 / 30.0, abs=0.021)
    k = round(2.0 / 0.02)  # 2 s after the goal: half way
    assert res.states[0, k, 0] == pytest.approx(SCEN.goals[0][0] + 0.5, abs=1e-6)
    assert res.reached and res.final_errors.max() < 1e-9
    assert [r.t for r in res.replans] == pytest.approx([0.5, 1.5])
    assert res.replans[1].plan.states.shape == (3, 17, 3)
    report = report_dict(res)
    assert [r["id"] for r in report["robots"]] == list(SCEN.ids)
    assert report["summary"]["replans"] == 2 and report["summary"]["reached"]
    assert report["robots"][0]["start"][0] == pytest.approx(SCEN.goals[0][0] + 1.0)
    paths = write_outputs(report, run_view(res), tmp_path / "out", gif=False)
    assert paths["png"].stat().st_size > 10_000


def test_unreached_goal_is_reported(tmp_path):
    bag = tmp_path / "run.mcap"
    write_run(bag)
    run = load_run(bag, SCEN.ids)
    early = {i: run.pose_times[i] < T0 + 3.0 for i in SCEN.ids}  # cut the recording half way
    for i in SCEN.ids:
        run.pose_times[i] = run.pose_times[i][early[i]]
        run.pose_states[i] = run.pose_states[i][early[i]]
    res = run_result(SCEN, run, "milp", 0.2, goal_tolerance=0.03)
    assert not res.reached and res.final_errors.min() > 0.4


def test_a_topic_filter_that_matches_nothing_reads_nothing(tmp_path):
    bag = tmp_path / "run.mcap"
    write_run(bag)
    assert list(read_messages(bag, ["/nobody/here"])) == []


def _write_obstacles(path, vx: float) -> None:
    """A 0.2 m box published at 10 Hz (as formation-sim-node does) moving at (vx, 0) m/s along
    jetbot1's lane: at vx = 0.25 it starts 2 m ahead of jetbot1's start (T0 + 1 s) and drives into
    it head-on around T0 + 3.4 s."""
    from formation_msgs_py.convert import obstacles_to_msg
    from formation_msgs_py.obstacles import add_update

    x0, y0 = SCEN.goals[0][0] + 1.0 - 2.0 + 0.1, SCEN.goals[0][1]  # its centre, 2 m along -x
    with BagWriter(path) as w:
        write_run_into(w)
        for k in range(0, 60):
            t = T0 + 0.1 * k
            x = x0 + 2 * 0.1 + vx * (t - T0)  # its centre moves at vx from x0 + 0.2 at T0
            box = [(x - 0.1, y0 - 0.1), (x + 0.1, y0 - 0.1), (x + 0.1, y0 + 0.1), (x - 0.1, y0 + 0.1)]
            msg = obstacles_to_msg(
                [add_update("sim/0", vertices=box, velocity=(vx, 0.0), stamp_ns=int(t * NS), lifetime_s=0.8)]
            )
            w.write(names.OBSTACLES_TOPIC, names.MARKERS_TYPE, int(t * NS) + 5, serialize_message(msg))


def write_run_into(w) -> None:  # write_run's messages into an open writer
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "r.mcap"
        write_run(p)
        for topic, msgtype, log_ns, raw in _raw_messages(p):
            w.write(topic, msgtype, log_ns, raw)


def _raw_messages(path):
    with AnyReader([path]) as r:
        for c, ts, raw in r.messages():
            yield c.topic, c.msgtype, ts, raw


def test_a_report_judges_against_the_recorded_moving_obstacles(tmp_path):
    import dataclasses

    from formation_planner.ros.report import obstacle_tracks

    free = dataclasses.replace(SCEN, obstacles=(), obstacle_names=())  # only the recorded box counts

    hit = tmp_path / "hit.mcap"
    _write_obstacles(hit, 0.25)
    run = load_run(hit, SCEN.ids)
    assert len(run.obstacle_msgs) == 60
    spans = obstacle_tracks(run.obstacle_msgs, T0 + 7.0)
    assert len(spans) == 1 and spans[0].velocity == (0.25, 0.0)  # consistent messages: one straight span
    res = run_result(free, run, "milp", 0.2, goal_tolerance=0.03)
    report = report_dict(res)
    assert report["obstacle_motion"] == [
        {"velocity": [0.25, 0.0], "appears": 0.0, "disappears": pytest.approx(5.7, abs=0.05)}
    ]
    assert report["summary"]["collisions"] > 0 and report["summary"]["min_obstacle_clearance_m"] < -0.05
    from formation_planner.metrics import report_figures

    assert report_figures(report, 0.03).collided  # the sweep's judge agrees, from the raw report
    # the same box standing still where it starts: never reached by the robot (it drives away)
    miss = tmp_path / "miss.mcap"
    _write_obstacles(miss, 0.0)
    res = run_result(free, load_run(miss, SCEN.ids), "milp", 0.2, goal_tolerance=0.03)
    rep = report_dict(res)
    assert rep["summary"]["collisions"] == 0 and rep["summary"]["min_obstacle_clearance_m"] > 0.1


def test_a_name_ending_in_mcap_is_one_mcap_file_and_another_name_a_rosbag2_directory(tmp_path):
    single, folder = tmp_path / "run.mcap", tmp_path / "bag"
    write_run(single)
    write_run(folder)
    assert single.is_file() and single.read_bytes()[:8] == b"\x89MCAP0\r\n"  # the MCAP magic
    assert not (tmp_path / "run.mcap.partial").exists()
    assert sorted(p.name for p in folder.iterdir()) == ["bag_0.mcap", "metadata.yaml"]
    meta = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["relative_file_paths"] == ["bag_0.mcap"] and meta["files"][0]["path"] == "bag_0.mcap"
    # every layout reads the same, the file inside a directory too, with rosbags' own reader
    counts = topic_counts(single)
    assert counts == topic_counts(folder) == topic_counts(folder / "bag_0.mcap")
    for path in (single, folder, folder / "bag_0.mcap"):
        with AnyReader([path]) as r:
            assert sum(c.msgcount for c in r.connections) == sum(counts.values())
    # overwriting replaces either layout
    write_run(single, overwrite=True)
    write_run(folder, overwrite=True)
    assert topic_counts(single) == counts and topic_counts(folder) == counts


def test_an_output_that_cannot_be_created_is_a_bag_error(tmp_path):
    (tmp_path / "afile").write_text("x")
    with pytest.raises(BagError, match="is a file, not a directory"):
        BagWriter(tmp_path / "afile" / "run.mcap")
    (tmp_path / "notabag").mkdir()
    with pytest.raises(BagError, match="not a rosbag2 recording"):
        BagWriter(tmp_path / "notabag", overwrite=True)
