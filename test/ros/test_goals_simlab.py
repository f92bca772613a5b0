"""Goal resolution against a scenario (ros.goals) and the simulated JetBots (ros.simlab)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formation_msgs_py.goal import GoalError, GoalRequest
from formation_planner.ros.goals import resolve_goal, scenario_goal
from formation_planner.ros.settings import REPO_ROOT, SimNodeSettings
from formation_planner.ros.simlab import SimLab
from formation_planner.scenario import load_scenario

SCEN = load_scenario(REPO_ROOT / "config" / "scenarios" / "seed_4.yaml")


def test_a_triangle_goes_to_the_robots_with_the_least_travel():
    req = GoalRequest(shape="triangle", centre=(-2.7, 0.2), heading=math.pi, spacing=0.55)
    res = resolve_goal(SCEN, req)
    g = np.array([res.goals[i] for i in SCEN.ids])
    assert g.mean(axis=0) == pytest.approx([-2.7, 0.2])
    d = np.linalg.norm(g[:, None] - g[None], axis=2)[np.triu_indices(3, 1)]
    assert d == pytest.approx([0.55] * 3)
    # the apex (forward, -x) goes to jetbot3, which starts in front of the other two
    assert res.goals["jetbot3"][0] == pytest.approx(g[:, 0].min())
    assert res.formation.leader == "jetbot1"
    lead = np.array(res.goals["jetbot1"])
    assert res.formation.offsets["jetbot2"] == pytest.approx(tuple(np.array(res.goals["jetbot2"]) - lead))
    assert [r.goal for r in res.scenario.robots] == [res.goals[i] for i in SCEN.ids]


def test_default_heading_faces_the_direction_of_travel():
    cy = float(SCEN.starts[:, 1].mean())
    res = resolve_goal(SCEN, GoalRequest(shape="line", centre=(-2.5, cy)))
    g = np.array([res.goals[i] for i in SCEN.ids])
    # the robots travel towards -x, so the line abreast faces -x: its slots differ in y only
    assert np.ptp(g[:, 0]) == pytest.approx(0.0, abs=1e-9)
    assert np.ptp(g[:, 1]) == pytest.approx(1.1)


def test_scenario_goal_round_trips():
    req = scenario_goal(SCEN, "demo")
    res = resolve_goal(SCEN, req, goal_in_force=False)
    assert dict(res.goals) == {r.id: r.goal for r in SCEN.robots} and req.goal_id == "demo"


def test_subset_slots_before_any_goal_are_refused():
    with pytest.raises(GoalError, match="every robot a slot"):
        resolve_goal(SCEN, GoalRequest(slots={"jetbot1": (0.0, 0.0)}), goal_in_force=False)


def lab(**kw) -> SimLab:
    return SimLab(
        ("a", "b"), np.array([[0.0, 0.0, 0.0], [1.0, 1.0, math.pi / 2]]), SimNodeSettings(**kw), 10.0
    )


def test_commands_integrate_exactly_and_persist_until_their_timeout():
    s = lab(cmd_timeout_s=5.0)
    s.command("a", 0.2, 0.0, 10.0)
    s.command("b", 0.1, 0.5, 10.0)
    s.advance(11.0)
    s.advance(12.0)
    a, b = s.truth()
    assert a == pytest.approx([0.4, 0.0, 0.0])  # the command stays in force, like a motor HAT
    r = 0.1 / 0.5
    assert b[:2] == pytest.approx([1.0 - r * (1 - math.cos(1.0)), 1.0 + r * math.sin(1.0)])
    assert s.current_command("a") == (0.2, 0.0)


def test_a_robot_stops_cmd_timeout_s_after_its_last_command_like_jetbot_motors():
    from jetbot_driver.motor_settings import MotorsNodeSettings

    assert SimNodeSettings().cmd_timeout_s == MotorsNodeSettings().cmd_timeout_s == 0.25
    s = lab(cmd_latency_s=0.1)
    for k in range(10):  # 20 Hz commands for 0.5 s, then silence
        s.command("a", 0.2, 0.0, 10.0 + 0.05 * k)
    s.advance(10.3)  # the commands keep it going (none is 0.25 s old yet)
    assert s.truth()[0, 0] == pytest.approx(0.2 * 0.2)
    s.advance(13.0)
    # the last command (10.45 s) took effect at 10.55 s and timed out 0.25 s later
    assert s.truth()[0, 0] == pytest.approx(0.2 * (10.8 - 10.1))
    assert s.current_command("a") == (0.0, 0.0) and s.timeouts == 1
    s.command("a", 0.1, 0.0, 13.0)  # the next command drives it again
    s.advance(13.2)
    assert s.truth()[0, 0] == pytest.approx(0.2 * 0.7 + 0.1 * 0.1)


def test_the_estop_stops_every_robot_and_commands_are_ignored_until_the_release():
    s = lab(cmd_timeout_s=5.0)
    s.command("a", 0.2, 0.0, 10.0)
    s.command("b", 0.2, 0.0, 10.0)
    s.estop(True, 10.5)
    s.command("a", 0.3, 0.0, 10.6)  # ignored while stopped
    s.advance(12.0)
    assert s.truth()[0, 0] == pytest.approx(0.1)
    assert s.truth()[1, :2] == pytest.approx([1.0, 1.1])
    s.estop(False, 12.0)
    s.advance(12.5)  # released: still at rest until a new command
    assert s.truth()[0, 0] == pytest.approx(0.1)
    s.command("a", 0.2, 0.0, 12.5)
    s.advance(13.0)
    assert s.truth()[0, 0] == pytest.approx(0.2)


def test_command_changes_take_effect_at_their_time():
    s = lab(cmd_timeout_s=5.0)
    s.command("a", 0.2, 0.0, 10.0)
    s.command("a", 0.0, 0.0, 10.5)
    s.advance(12.0)
    assert s.truth()[0, 0] == pytest.approx(0.1)


def test_latency_and_slip():
    s = lab(cmd_latency_s=0.25, slip=0.2, cmd_timeout_s=5.0)
    s.command("a", 0.2, 0.0, 10.0)
    s.advance(11.0)
    assert s.truth()[0, 0] == pytest.approx(0.2 * 0.8 * 0.75)
    s.command("a", float("nan"), 0.0, 11.0)  # ignored
    s.advance(12.0)
    assert s.truth()[0, 0] == pytest.approx(0.2 * 0.8 * 1.75)


def test_measurement_noise_is_seeded_and_truth_is_not_noisy():
    m1 = lab(pose_noise_m=0.01, seed=3).measure()
    m2 = lab(pose_noise_m=0.01, seed=3).measure()
    assert m1 == pytest.approx(m2)
    s = lab(pose_noise_m=0.01, seed=3)
    assert not np.allclose(s.measure()[:, :2], s.truth()[:, :2])
    assert s.truth()[0] == pytest.approx([0.0, 0.0, 0.0])


def test_the_demo_never_joins_the_shells_domain():
    from formation_planner.ros.demo import demo_domain_id

    assert demo_domain_id(1000, None) == 1000 % 90 + 5
    assert demo_domain_id(1000, str(1000 % 90 + 5)) != 1000 % 90 + 5
    assert all(5 <= demo_domain_id(p, "42") <= 94 and demo_domain_id(p, "42") != 42 for p in range(400))
