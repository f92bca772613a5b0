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
