"""The planner node's decisions without ROS (formation_planner.ros.supervisor)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from formation_msgs_py.status import PlannerState
from formation_planner.plan import Plan, PlanResult, PlanStatus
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


def moving_plan(t0: float) -> PlanResult:
    """Every robot drives at 0.25 m/s along its heading (pi: towards -x)."""
    inputs = np.tile([0.25, 0.0], (3, 16, 1))
    st = np.empty((3, 17, 3))
    for r, rob in enumerate(SCEN.robots):
        st[r, :, 0] = rob.start[0] - 0.25 * 0.2 * np.arange(17)
        st[r, :, 1] = rob.start[1]
        st[r, :, 2] = rob.start[2]
    return PlanResult(PlanStatus.OPTIMAL, Plan(SCEN.ids, t0, 0.2, st, inputs), 0.04, "ok")


def test_nothing_is_planned_before_every_robot_has_a_pose():
    s = sup()
    t = s.tick(NOW)
    assert t.state is PlannerState.WAITING_FOR_POSES and t.action is Action.NONE
    assert "['jetbot1', 'jetbot2', 'jetbot3']" in t.reason
    s.on_pose("jetbot1", PoseSample(3.0, 0.41, 3.14, NOW, NOW))
    s.on_pose("jetbot3", PoseSample(2.5, 0.14, 3.14, NOW, NOW))
    t = s.tick(NOW + 0.1)
    assert t.action is Action.NONE and "['jetbot2']" in t.reason and "/jetbot2/pose" in t.reason
    assert s.status(NOW).waiting_for == ("jetbot2",)


def test_waits_for_a_goal_then_plans_from_the_newest_pose_stamp():
    s = sup()
    feed(s, NOW)
    t = s.tick(NOW + 0.05)
    assert t.state is PlannerState.WAITING_FOR_GOAL and t.action is Action.NONE
    ok, _ = s.on_goal_text(GOAL, NOW + 0.06)
    assert ok
    t = s.tick(NOW + 0.1)
    assert t.action is Action.PLAN and t.state is PlannerState.PLANNING
    assert t.goal_update is not None and t.t0 == NOW  # the capture time, not the tick time
    assert t.poses is not None and t.poses[:, :2] == pytest.approx(SCEN.starts[:, :2])
    s.on_plan_result(moving_plan(t.t0), t)
    again = s.tick(NOW + 0.2)  # no newer pose: the last plan stands
    assert again.action is Action.NONE and again.goal_update is None
    feed(s, NOW + 0.15)
    assert s.tick(NOW + 0.2).action is Action.PLAN
    feed(s, NOW + 5.0)  # a stamp from the future (clocks apart): t0 is clamped to now
    assert s.tick(NOW + 0.3).t0 == NOW + 0.3


@pytest.mark.parametrize(
    ("goal", "reason"),
    [
        ("{oops", "not valid JSON"),
        ('{"slots": {"jetbot1": [NaN, 0.4]}}', "not a number"),
        ('{"slots": {"jetbot9": [0.0, 0.0]}}', "unknown robot(s) ['jetbot9']"),
        ('{"slots": {"jetbot1": [1.5, 0.1]}}', "inside obstacle 0"),
        ('{"slots": {"jetbot1": [5.0, 0.1]}}', "outside the arena"),
        ('{"slots": {"jetbot1": [0.0, 0.0], "jetbot2": [0.05, 0.0]}}', "closer than d_min"),
        ('{"shape": "square", "centre": [0, 0]}', "needs 4, 9, 16"),
        ('{"shape": "line", "centre": [9, 0]}', "centre (9.000, 0.000) is outside the arena"),
        ('{"shape": "line", "centre": [0, 0], "leader": "jetbot7"}', "leader 'jetbot7'"),
        ('{"shape": "line", "centre": [0, 0], "spacing": 0.1}', "closer than d_min"),
    ],
)
def test_a_bad_goal_is_rejected_with_its_reason_and_the_goal_in_force_stays(goal, reason):
    s = sup()
    feed(s, NOW)
    assert s.on_goal_text(GOAL, NOW)[0]
    s.tick(NOW + 0.01)
    before = dict(s.goal_info or {})
    ok, why = s.on_goal_text(goal, NOW + 0.1)
    assert not ok and reason in why
    st = s.status(NOW + 0.2)
    assert st.last_rejection is not None and reason in st.last_rejection["reason"]
    assert st.goal == before and st.goals_received == 2
    assert s.tick(NOW + 0.2).goal_update is None  # the planner is not told anything new


def test_the_first_goal_must_give_every_robot_a_slot_and_the_id_is_echoed():
    s = sup()
    ok, why = s.on_goal_text('{"slots": {"jetbot1": [-2.5, 0.41]}, "id": "partial"}', NOW)
    assert not ok and "missing ['jetbot2', 'jetbot3']" in why
    assert s.last_rejection is not None and s.last_rejection["id"] == "partial"
    assert s.on_goal_text(GOAL, NOW)[0]
    ok, _ = s.on_goal_text('{"slots": {"jetbot1": [-2.4, 0.45]}, "id": "moved"}', NOW)
    assert ok and s.goal_info is not None and s.goal_info["id"] == "moved"
    assert s.goal_info["goals"]["jetbot2"] == [-2.5, -0.14]  # the others keep theirs


def test_a_stale_robot_is_an_obstacle_at_its_last_pose_and_the_others_hold():
    s = sup(pose_timeout_s=0.5, hold_lead_s=0.1)
    feed(s, NOW)
    s.on_goal_text(GOAL, NOW)
    t = s.tick(NOW + 0.05)
    s.on_plan_result(moving_plan(t.t0), t)
    # jetbot1 and jetbot3 keep reporting, jetbot2 falls silent after NOW
    for k in range(1, 8):
        tk = NOW + 0.1 * k
        for rid in ("jetbot1", "jetbot3"):
            rob = SCEN.robot(rid)
            s.on_pose(rid, PoseSample(rob.start[0] - 0.025 * k, rob.start[1], rob.start[2], tk, tk))
    t = s.tick(NOW + 0.7)
    assert t.state is PlannerState.HOLDING and t.action is Action.HOLD
    assert "jetbot2" in t.reason and "obstacle at its last position" in t.reason
    assert s.status(NOW + 0.7).stale == ("jetbot2",)
    hold = t.hold
    assert hold is not None and np.all(hold.inputs == 0)
    assert np.allclose(hold.states, hold.states[:, :1])  # at rest over the whole horizon
    i2 = SCEN.ids.index("jetbot2")
    assert hold.states[i2, 0] == pytest.approx(SCEN.robot("jetbot2").start)  # last known pose
    i1 = SCEN.ids.index("jetbot1")
    # jetbot1 stops where its plan puts it hold_lead_s ahead, not where it was last seen
    assert hold.states[i1, 0, 0] == pytest.approx(3.0 - 0.25 * (0.7 + 0.1 - 0.0), abs=1e-6)
    later = s.tick(NOW + 0.9)  # the hold does not creep along with time
    assert (
        later.hold is not None and np.allclose(later.hold.states, hold.states) and later.hold.t0 == NOW + 0.9
    )
    s.on_pose("jetbot2", PoseSample(3.0, -0.14, 3.14, NOW + 0.95, NOW + 0.95))
    back = s.tick(NOW + 1.0)
    assert back.action is Action.PLAN and back.reset  # planning again, from scratch


def test_goal_reached_holds_with_hysteresis():
    s = sup(goal_tolerance_m=0.03, goal_hysteresis=2.0)
    at_goal = {r.id: (r.goal[0] + 0.02, r.goal[1], 3.14) for r in SCEN.robots}
    feed(s, NOW, at_goal)
    s.on_goal_text(GOAL, NOW)
    t = s.tick(NOW + 0.05)
    assert t.state is PlannerState.GOAL_REACHED and t.action is Action.HOLD and "within 0.03 m" in t.reason
    drift = {r.id: (r.goal[0] + 0.05, r.goal[1], 3.14) for r in SCEN.robots}  # < 2 x tolerance
    feed(s, NOW + 0.1, drift)
    assert s.tick(NOW + 0.15).state is PlannerState.GOAL_REACHED
    far = {r.id: (r.goal[0] + 0.07, r.goal[1], 3.14) for r in SCEN.robots}
    feed(s, NOW + 0.2, far)
    t = s.tick(NOW + 0.25)
    assert t.state is PlannerState.PLANNING and t.action is Action.PLAN and t.reset


def test_scenario_goals_can_be_in_force_from_the_start_and_markers_show_them():
    s = sup(use_scenario_goals=True)
    feed(s, NOW)
    t = s.tick(NOW + 0.05)
    assert t.action is Action.PLAN and t.goal_update is not None
    s.on_plan_result(moving_plan(t.t0), t)
    kinds = {(m.ns, m.marker_id) for m in s.markers()}
    assert {("goals", 0), ("goals", 2), ("plans", 1), ("obstacles", 2), ("arena", 0)} <= kinds
    st = s.status(NOW + 0.1).to_dict()
    assert st["replan"]["status"] == "optimal" and st["solve_ms"]["count"] == 1
    assert st["goal"]["source"] == "scenario file"
