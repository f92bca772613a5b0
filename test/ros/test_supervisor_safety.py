"""The planner node's safety decisions without ROS: e-stop, stop plan, goal kept across restarts,
uncontrolled robots, diagnostics levels (formation_planner.ros.supervisor, .goal_state, .health)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from formation_msgs_py.diagnostics import Level
from formation_msgs_py.status import PlannerState, PlannerStatus
from formation_planner.plan import Plan, PlanResult, PlanStatus
from formation_planner.ros.goal_state import (
    GoalStateError,
    SavedGoal,
    goal_state_path,
    load_goal_state,
    save_goal_state,
)
from formation_planner.ros.health import percentile, planner_report
from formation_planner.ros.settings import REPO_ROOT, PlannerNodeSettings
from formation_planner.ros.supervisor import Action, PoseSample, Supervisor
from formation_planner.scenario import load_scenario

SCEN = load_scenario(REPO_ROOT / "config" / "scenarios" / "seed_4.yaml")
GOAL = json.dumps({"slots": {r.id: list(r.goal) for r in SCEN.robots}, "id": "g1"})
NOW = 1_797_000_000.0


def sup(**kw) -> Supervisor:
    return Supervisor(SCEN, PlannerNodeSettings(**kw), "milp", 0.2, 16)


def feed(s: Supervisor, t: float, poses=None) -> None:
    for r in SCEN.robots:
        x, y, th = (poses or {}).get(r.id, r.start)
        s.on_pose(r.id, PoseSample(x, y, th, t, t + 0.01))


def moving_plan(t0: float, x0: dict[str, float] | None = None, v: float = 0.25) -> PlanResult:
    """Every robot drives at ``v`` towards -x from ``x0`` (default: its start)."""
    inputs = np.tile([v, 0.0], (3, 16, 1))
    st = np.empty((3, 17, 3))
    for r, rob in enumerate(SCEN.robots):
        st[r, :, 0] = (x0 or {}).get(rob.id, rob.start[0]) - v * 0.2 * np.arange(17)
        st[r, :, 1] = rob.start[1]
        st[r, :, 2] = rob.start[2]
    return PlanResult(PlanStatus.OPTIMAL, Plan(SCEN.ids, t0, 0.2, st, inputs), 0.04, "ok")


def test_the_estop_holds_every_robot_where_it_is_until_the_release_then_replans_from_scratch():
    s = sup()
    feed(s, NOW)
    s.on_goal_text(GOAL, NOW)
    t = s.tick(NOW + 0.05)
    s.on_plan_result(moving_plan(t.t0), t, NOW + 0.1)
    assert s.on_estop(True, NOW + 0.2) and not s.on_estop(True, NOW + 0.25)
    moved = {r.id: (r.start[0] - 0.05, r.start[1], r.start[2]) for r in SCEN.robots}
    feed(s, NOW + 0.3, moved)
    t = s.tick(NOW + 0.4)
    assert (
        t.state is PlannerState.ESTOPPED
        and t.action is Action.HOLD
        and "formation-estop --release" in t.reason
    )
    assert t.hold is not None and np.all(t.hold.inputs == 0)
    # at the measured poses (not ahead on the plan: the robots stopped where the stop caught them)
    assert t.hold.states[:, 0] == pytest.approx(np.array([moved[i] for i in SCEN.ids]))
    assert np.allclose(t.hold.states, t.hold.states[:, :1])
    st = s.status(NOW + 0.4)
    assert st.estop and st.state is PlannerState.ESTOPPED
    # a goal sent during the stop is taken in but nothing is planned
    assert s.on_goal_text('{"slots": {"jetbot1": [-2.4, 0.45]}, "id": "g2"}', NOW + 0.5)[0]
    t = s.tick(NOW + 0.6)
    assert t.action is Action.HOLD and t.goal_update is not None
    assert s.on_estop(False, NOW + 0.7)
    feed(s, NOW + 0.75, moved)
    t = s.tick(NOW + 0.8)
    assert t.state is PlannerState.PLANNING and t.action is Action.PLAN and t.reset
    assert not s.status(NOW + 0.8).estop


def test_the_estop_without_a_goal_or_poses_publishes_nothing():
    s = sup()
    s.on_estop(True, NOW)
    t = s.tick(NOW + 0.1)
    assert t.state is PlannerState.ESTOPPED and t.action is Action.NONE and "no pose yet" in t.reason
    feed(s, NOW + 0.1)
    t = s.tick(NOW + 0.2)
    assert t.action is Action.NONE and "no goal in force" in t.reason


def test_the_stop_plan_is_one_pose_per_robot_at_its_measured_pose_already_due():
    s = sup()
    assert s.stop_plan(NOW) is None  # no poses: nothing was ever planned
    poses = {r.id: (r.start[0] - 0.3, r.start[1] + 0.01, 3.0) for r in SCEN.robots}
    feed(s, NOW, poses)
    p = s.stop_plan(NOW + 0.5)
    assert p is not None and p.horizon == 0 and p.t0 == NOW + 0.5 and p.t_end == NOW + 0.5
    assert p.states[:, 0] == pytest.approx(np.array([poses[i] for i in SCEN.ids]))
    from formation_msgs_py.convert import plan_to_paths

    pytest.importorskip("nav_msgs.msg")
    from formation_msgs_py.convert import path_to_arrays

    times, states, inputs = path_to_arrays(plan_to_paths(p)["jetbot2"])
    assert times == pytest.approx([NOW + 0.5]) and inputs.shape == (0, 2)
    assert states[0] == pytest.approx(poses["jetbot2"])


def test_the_goal_in_force_is_kept_and_a_restarted_supervisor_restores_it(tmp_path):
    s = sup()
    feed(s, NOW)
    assert s.saved_goal(1000.0) is None
    s.on_goal_text('{"shape": "triangle", "centre": [-2.7, 0.2], "heading": 3.14, "id": "tri"}', NOW)
    saved = s.saved_goal(1000.0)
    assert saved is not None and saved.scenario == SCEN.name and saved.robots == SCEN.ids
    path = tmp_path / "state" / "goal.json"
    save_goal_state(path, saved)
    assert load_goal_state(path) == saved
    # a new planner: explicit slots, so the assignment does not depend on where the robots are now
    s2 = sup()
    ok, why = s2.restore_goal(load_goal_state(path), 1030.0, NOW + 60, str(path))
    assert ok and "restored" in why
    assert s2.goal_info is not None and s2.goal_info["source"] == "state file" and s2.goal_info["id"] == "tri"
    assert s2.goal_info["goals"] == s.goal_info["goals"] and s2.goal_info["restored_age_s"] == 30.0
    feed(s2, NOW + 61)
    t = s2.tick(NOW + 61.1)
    assert t.action is Action.PLAN and t.goal_update is not None
    assert s2.status(NOW + 61.1).goal["source"] == "state file"


@pytest.mark.parametrize(
    ("saved", "age", "reason"),
    [
        (SavedGoal(SCEN.name, SCEN.ids, GOAL, 0.0), 700.0, "more than restore_goal_max_age_s 600"),
        (SavedGoal("other", SCEN.ids, GOAL, 0.0), 5.0, "kept for scenario 'other'"),
        (SavedGoal(SCEN.name, ("a", "b"), GOAL, 0.0), 5.0, "with robots ['a', 'b']"),
        (SavedGoal(SCEN.name, SCEN.ids, '{"slots": {"jetbot1": [9, 9]}}', 0.0), 5.0, "missing"),
    ],
)
def test_a_goal_too_old_for_another_scenario_or_invalid_is_not_restored(saved, age, reason):
    s = sup()
    ok, why = s.restore_goal(saved, age, NOW, "f.json")
    assert not ok and reason in why and "f.json" in why
    assert s.goal is None and s.last_rejection is not None and reason in s.last_rejection["reason"]


def test_goal_state_paths_and_unreadable_files(tmp_path):
    env = {"XDG_STATE_HOME": str(tmp_path), "ROS_DOMAIN_ID": "42"}
    assert goal_state_path("auto", env) == tmp_path / "formation-stack" / "planner_goal_domain42.json"
    assert goal_state_path("", env) is None
    assert goal_state_path(str(tmp_path / "x.json"), env) == tmp_path / "x.json"
    assert load_goal_state(tmp_path / "missing.json") is None
    bad = tmp_path / "bad.json"
    for text, why in [
        ("{oops", "not JSON"),
        ('{"schema": "x"}', "not a formation_goal_state/1"),
        ('{"schema": "formation_goal_state/1", "saved_at": "now", "goal": "", "robots": []}', "saved_at"),
        ('{"schema": "formation_goal_state/1", "saved_at": 1, "goal": {}, "robots": []}', "goal must"),
    ]:
        bad.write_text(text)
        with pytest.raises(GoalStateError, match=why):
            load_goal_state(bad)


def test_an_uncontrolled_robot_is_in_the_tick_and_the_status_with_its_velocity():
    s = sup()
    feed(s, NOW)
    s.on_goal_text(GOAL, NOW)
    t_plan = NOW
    xs = {r.id: float(r.start[0]) for r in SCEN.robots}
    ticks = []
    for k in range(1, 91):  # 3 s of 30 Hz poses, 10 Hz replans
        tk = NOW + k / 30.0
        for r in SCEN.robots:
            # jetbot2 drives on towards +y while its plans say -x at 0.25 m/s, like the others do
            if r.id == "jetbot2":
                s.on_pose(r.id, PoseSample(r.start[0], r.start[1] + 0.2 * (tk - NOW), 3.14, tk, tk))
            else:
                xs[r.id] = r.start[0] - 0.25 * (tk - NOW)
                s.on_pose(r.id, PoseSample(xs[r.id], r.start[1], 3.14, tk, tk))
        if tk - t_plan >= 0.1 - 1e-9:
            t_plan = tk
            t = s.tick(tk)
            ticks.append(t)
            if t.action is Action.PLAN:
                s.on_plan_result(moving_plan(tk, xs | {"jetbot2": s.poses["jetbot2"].x}), t, tk + 0.02)
    last = ticks[-1]
    assert set(last.uncontrolled) == {"jetbot2"}
    assert last.uncontrolled["jetbot2"] == pytest.approx((0.0, 0.2), abs=0.01)
    assert not any(t.uncontrolled for t in ticks if t.goal_update is not None)  # the grace after a goal
    st = s.status(NOW + 3.0)
    assert set(st.uncontrolled) == {"jetbot2"} and st.uncontrolled["jetbot2"]["v"] == pytest.approx(
        [0.0, 0.2], abs=0.01
    )
    back = PlannerStatus.from_json(st.to_json())
    assert back.uncontrolled == st.to_dict()["uncontrolled"]
    r = s.diagnostics("/formation_planner", NOW + 3.0)
    assert r.level is Level.WARN and "jetbot2" in r.message and r.hardware_id == "formation"
    s.on_estop(True, NOW + 3.0)  # while stopped nobody is judged
    assert not s.tick(NOW + 3.1).uncontrolled


def status(**kw) -> PlannerStatus:
    base = {"state": PlannerState.PLANNING, "reason": "replanning", "stamp": NOW, "planner": "milp"}
    return PlannerStatus(**(base | kw))


@pytest.mark.parametrize(
    ("kw", "level", "text"),
    [
        ({}, Level.OK, "planning"),
        ({"state": PlannerState.GOAL_REACHED}, Level.OK, "goal reached"),
        ({"state": PlannerState.WAITING_FOR_GOAL}, Level.OK, "waiting for goal"),
        ({"state": PlannerState.WAITING_FOR_POSES, "waiting_for": ("jetbot2",)}, Level.STALE, "jetbot2"),
        ({"state": PlannerState.HOLDING, "stale": ("jetbot2",)}, Level.WARN, "stale poses"),
        ({"state": PlannerState.ESTOPPED, "estop": True}, Level.WARN, "e-stop"),
        ({"state": PlannerState.ERROR, "reason": "planner failed: boom"}, Level.ERROR, "boom"),
    ],
)
def test_planner_report_levels(kw, level, text):
    r = planner_report("/formation_planner", status(**kw), [40.0, 50.0, 60.0], 0, 3, 0.1, 0.25)
    assert r.level is level and text in r.message
    kv = dict(r.key_values())
    assert kv["solve_ms_p50"] == "50" and kv["replans"] == "3" and kv["fallback_rate"] == "0"


def test_planner_report_warns_on_fallbacks_and_slow_solves():
    r = planner_report("/p", status(), [40.0] * 10, 3, 10, 0.1, 0.25)
    assert r.level is Level.WARN and "30% of the last 10 replans fell back" in r.message
    r = planner_report("/p", status(), [40.0] * 5 + [150.0] * 5, 0, 10, 0.1, 0.25)
    assert r.level is Level.WARN and "exceeds the replan period 100 ms" in r.message
    r = planner_report("/p", status(), [], 0, 0, 0.1, 0.25)
    assert r.level is Level.OK and dict(r.key_values())["solve_ms_p95"] == "-"
    assert percentile([1.0, 2.0, 3.0, 4.0], 50) == pytest.approx(2.5) and percentile([], 99) is None
