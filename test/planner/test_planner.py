"""MilpPlanner: known answers, honest statuses, safe fallbacks, property tests on random scenarios."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from formation_planner.exceptions import ProblemDefinitionError, ScenarioError
from formation_planner.plan import Plan, PlanStatus
from formation_planner.planner import MilpPlanner, make_planner, stuck_robots
from formation_planner.receding import argmin_with_lower_bound
from formation_planner.safety import check_plan, trajectory_figures
from formation_planner.scenario import Scenario, scenario_from_dict
from formation_planner.settings import PlannerKind


def scen(
    robots: list[dict[str, Any]], obstacles: list[list[list[float]]] | None = None, **kw: Any
) -> Scenario:
    """A scenario; its planners run in deterministic mode (work limits) unless ``planner`` says
    otherwise, so that what a test judges does not depend on the machine's load."""
    d: dict[str, Any] = {
        "arena": {"x": [-3.5, 3.5], "y": [-1.5, 1.5]},
        "robots": robots,
        "obstacles": [{"vertices": v} for v in obstacles or []],
        "planner": {"milp": {"deterministic": True}, "ccilq": {"deterministic": True}},
    }
    d.update(kw)
    return scenario_from_dict(d)


def test_one_robot_in_free_space_goes_straight_at_full_speed() -> None:
    s = scen([{"id": "r", "radius": 0.08, "start": [-2.0, 0.3, 0.0], "goal": [2.0, 0.3]}])
    res = make_planner(s).plan(0.0, s.starts)
    assert res.status is PlanStatus.OPTIMAL
    P = res.plan.states[0]
    assert np.abs(P[:, 1] - 0.3).max() < 1e-6  # on the line
    assert np.abs(P[:, 2]).max() < 1e-6  # heading unchanged
    step = np.diff(P[:, 0])
    # full speed, except the last step: moving then would cut the goal term once (w_goal = 0.35 per
    # metre) and cost smoothness (w_smooth = 0.45 per metre), so the plan ends at rest there
    assert step[:-1] == pytest.approx(np.full(len(step) - 1, 0.3 * res.plan.dt), abs=1e-6)
    assert step[-1] == pytest.approx(0.0, abs=1e-6)


def test_every_result_carries_status_and_time() -> None:
    s = scen([{"id": "r", "radius": 0.08, "start": [-2.0, 0.3, 0.0], "goal": [2.0, 0.3]}])
    res = make_planner(s).plan(0.0, s.starts)
    assert isinstance(res.status, PlanStatus)
    assert 0.0 < res.solve_time_s < 5.0
    assert res.message


def seed_like(time_limit: float | None = None) -> Scenario:
    d: dict[str, Any] = {}
    if time_limit is not None:  # a wall-clock limit that no solve can meet
        d = {
            "planner": {
                "milp": {"time_limit": time_limit, "improve_time_limit": time_limit, "deterministic": False}
            }
        }
    return scen(
        [
            {"id": "a", "radius": 0.08, "start": [3.0, 0.41, math.pi], "goal": [-2.5, 0.41]},
            {"id": "b", "radius": 0.08, "start": [3.0, -0.14, math.pi], "goal": [-2.5, -0.14]},
        ],
        [[[1.0, -0.4], [2.0, -0.4], [2.0, 0.6], [1.0, 0.6]]],
        **d,
    )


def _remaining(planner: MilpPlanner, poses: np.ndarray) -> np.ndarray:
    """Geodesic length left to each goal, recomputed here on a router of the test's own."""
    from formation_planner.guide import Router

    sc = planner.scenario
    r = Router(sc.obstacles, sc.arena, 0.08 + 0.02)
    out = []
    for p, g in zip(poses[:, :2], sc.goals, strict=True):
        path = r.path(p, g)
        out.append(float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))))
    return np.array(out)


def test_tiny_time_limit_without_a_previous_plan_takes_the_reactive_mode() -> None:
    """No solve fits in 10 us: the robots get the reactive plan, which starts where they are, is safe on
    raw geometry and takes every robot closer to its goal (it does not park them)."""
    s = seed_like(time_limit=1e-5)
    planner = MilpPlanner(s)
    res = planner.plan(0.0, s.starts)
    assert res.status is PlanStatus.REACTIVE and "reactive mode" in res.message
    assert np.allclose(res.plan.states[:, 0], s.starts)
    assert not check_plan(res.plan, s.radii, s.obstacles, s.arena, s.d_min)
    before, after = _remaining(planner, s.starts), _remaining(planner, res.plan.states[:, -1])
    assert np.all(after < before - 0.25)  # every robot moved at least 0.25 m along its way


def test_tiny_time_limit_after_a_plan_still_moves_every_robot_safely() -> None:
    s = seed_like()
    planner = MilpPlanner(s)
    first = planner.plan(0.0, s.starts)
    assert first.status.is_new_plan
    planner.settings = dataclasses.replace(
        planner.settings, time_limit=1e-5, improve_time_limit=1e-5, deterministic=False
    )
    t = 0.45
    now = first.plan.sample(t)
    res = planner.plan(t, now)
    assert res.status is PlanStatus.REACTIVE
    assert res.plan.t0 == t and np.allclose(res.plan.states[:, 0], now)
    assert not check_plan(res.plan, s.radii, s.obstacles, s.arena, s.d_min)
    assert np.all(_remaining(planner, res.plan.states[:, -1]) < _remaining(planner, now) - 0.25)


class _BrokenReactive(MilpPlanner):
    """A planner whose reactive plan drives robot 0 through the obstacle: the recovery must not use it."""

    def reactive_plan(self, t: float, x0: np.ndarray, horizon: int) -> Plan:
        states = np.repeat(x0[:, None, :], horizon + 1, axis=1)
        states[0, :, 0] = np.linspace(x0[0, 0], 1.5, horizon + 1)  # into the box at x in [1, 2]
        states[0, :, 1] = 0.0
        return Plan(self.scenario.ids, float(t), self.dt, states, np.zeros((len(x0), horizon, 2)))


def test_an_unsafe_reactive_plan_falls_back_to_the_previous_plan_then_holds() -> None:
    s = seed_like()
    planner = _BrokenReactive(s)
    first = planner.plan(0.0, s.starts)
    assert first.status.is_new_plan
    planner.settings = dataclasses.replace(
        planner.settings, time_limit=1e-5, improve_time_limit=1e-5, deterministic=False
    )
    t = 0.45
    res = planner.plan(t, first.plan.sample(t))
    assert res.status is PlanStatus.FALLBACK and "reactive plan failed verification" in res.message
    # the previous plan with the steps already done dropped: same samples, same times
    k = int(t // first.plan.dt)
    assert res.plan.t0 == pytest.approx(first.plan.t0 + k * first.plan.dt)
    assert np.allclose(res.plan.states[:, : first.plan.horizon + 1 - k], first.plan.states[:, k:])
    assert np.allclose(res.plan.states[:, -1], first.plan.states[:, -1])  # ends at rest where it ended
    assert not check_plan(res.plan, s.radii, s.obstacles, s.arena, s.d_min)
    # without a previous plan: every robot holds where it is
    fresh = _BrokenReactive(seed_like(time_limit=1e-5))
    hold = fresh.plan(0.0, s.starts)
    assert hold.status is PlanStatus.INFEASIBLE
    assert np.allclose(hold.plan.states, s.starts[:, None, :]) and np.all(hold.plan.inputs == 0)


def test_a_robot_pushed_inside_the_margin_still_gets_a_plan_that_does_not_get_closer() -> None:
    s = seed_like()
    # robot a 4 mm from the obstacle's top face (body clearance 0.08 m would need 0.68)
    starts = s.starts.copy()
    starts[0] = [1.5, 0.676, math.pi]
    res = make_planner(s).plan(0.0, starts)
    assert res.status.is_new_plan
    P = res.plan.states[0, :, :2]
    from formation_planner.safety import segments_polygon_distance

    d = segments_polygon_distance(P[:-1], P[1:], s.obstacles[0])
    assert d.min() >= 0.076 - 0.002 - 1e-6  # never more than the recovery tolerance closer


def test_bad_poses_are_rejected() -> None:
    s = seed_like()
    p = make_planner(s)
    with pytest.raises(ProblemDefinitionError, match="shape"):
        p.plan(0.0, np.zeros((3, 3)))
    with pytest.raises(ProblemDefinitionError, match="NaN"):
        p.plan(0.0, np.full((2, 3), np.nan))


def test_bad_goal_is_rejected_and_the_old_one_kept() -> None:
    s = seed_like()
    p = make_planner(s)
    with pytest.raises(ScenarioError, match="inside obstacle 0"):
        p.set_goals({"a": (1.5, 0.0)})
    with pytest.raises(ScenarioError, match="unknown robot"):
        p.set_goals({"zz": (0.0, 0.0)})
    assert p.scenario.robot("a").goal == (-2.5, 0.41)
    p.set_goals({"a": (-2.0, 1.0)})
    assert p.scenario.robot("a").goal == (-2.0, 1.0)


def test_make_planner_kinds() -> None:
    s = seed_like()
    assert make_planner(s, "milp").kind is PlannerKind.MILP
    with pytest.raises(ValueError):
        make_planner(s, "gurobi")


box_st = st.tuples(st.floats(-2.5, 2.0), st.floats(-1.2, 0.8), st.floats(0.2, 0.8), st.floats(0.2, 0.6))


@settings(
    max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much]
)
@given(
    boxes=st.lists(box_st, min_size=1, max_size=3),
    starts=st.lists(
        st.tuples(st.floats(-3.2, 3.2), st.floats(-1.3, 1.3), st.floats(-3.1, 3.1)), min_size=1, max_size=3
    ),
    goals=st.lists(st.tuples(st.floats(-3.2, 3.2), st.floats(-1.3, 1.3)), min_size=3, max_size=3),
    seed=st.integers(0, 10_000),
)
def test_every_plan_on_random_scenarios_is_safe_on_raw_geometry(
    boxes: list[tuple[float, float, float, float]],
    starts: list[tuple[float, float, float]],
    goals: list[tuple[float, float]],
    seed: int,
) -> None:
    """Random boxes, starts and goals: every plan of several replans (with pose noise) is re-checked
    against the raw obstacles, the arena and the separation, between samples."""
    obstacles = [[[x, y], [x + w, y], [x + w, y + h], [x, y + h]] for x, y, w, h in boxes]
    robots = [
        {"id": f"r{i}", "radius": 0.08, "start": list(s), "goal": list(goals[i])}
        for i, s in enumerate(starts)
    ]
    try:
        sc = scen(robots, obstacles, planner={"milp": {"time_limit": 2.0, "improve_time_limit": 1.0}})
    except ScenarioError:
        assume(False)
        return
    planner = make_planner(sc)
    rng = np.random.default_rng(seed)
    poses = sc.starts.copy()
    t = 0.0
    for _ in range(4):
        res = planner.plan(t, poses)
        bad = check_plan(res.plan, sc.radii, sc.obstacles, sc.arena, sc.d_min, tol=1e-6)
        assert not bad, f"{res.status}: {bad[0]}"
        t += 0.3
        poses = res.plan.sample(t)
        noisy = poses.copy()
        noisy[:, :2] += rng.normal(0, 0.002, (len(poses), 2))
        # keep the noise physical: no robot pushed into an obstacle body or a neighbour
        # (gated with the same tolerance as the check above: noise that puts a body 0.6 mm into
        # an obstacle is a start the planner may only keep, not fix, within one step)
        f = trajectory_figures(
            np.array([0.0]), noisy[:, None, :2], sc.radii, sc.obstacles, sc.arena, sc.d_min, tol=1e-6
        )
        if f.collisions == 0 and f.arena_exits == 0:
            poses = noisy


def test_robot_next_to_the_arena_wall_stays_inside() -> None:
    """The arena family: a goal at the wall pulls, the body stays inside (radius + margin)."""
    s = scen([{"id": "r", "radius": 0.08, "start": [0.0, 1.3, 1.5708], "goal": [1.0, 1.4]}])
    res = make_planner(s).plan(0.0, s.starts)
    assert res.status.is_new_plan
    y = res.plan.states[0, :, 1]
    assert y.max() <= 1.5 - 0.08 + 1e-9
    assert not check_plan(res.plan, s.radii, s.obstacles, s.arena, s.d_min)


def test_stuck_robots_known_answers() -> None:
    rem_nom = np.array([1.0, 0.2, 0.2, 0.005, 0.2])
    rem_guide = np.array([0.6, 0.15, 0.05, 0.0, 0.1])
    # 0: 0.4 m less progress; 1: near, rollout not twice as close; 2: near, rollout 4x closer;
    # 3: already within arrival_switch; 4: exactly twice as close is not enough
    assert stuck_robots(rem_nom, rem_guide, 0.3, 0.01).tolist() == [True, False, True, False, False]


def test_argmin_with_lower_bound_equals_the_brute_force_argmin() -> None:
    """Costs = bound + a random non-negative excess (so the bound is a lower bound), some infinite:
    the chunked search returns the brute-force argmin and evaluates fewer candidates when the excess
    is small."""
    rng = np.random.default_rng(3)
    evaluated, offered = 0, 0
    for trial in range(200):
        n = int(rng.integers(1, 300))
        bound = rng.uniform(0.0, 1.0, n)
        excess = rng.exponential(0.05 if trial % 2 else 0.5, n)
        excess[rng.uniform(size=n) < 0.2] = np.inf
        cost = bound + excess
        seen: list[int] = []

        def f(idx: np.ndarray, cost: np.ndarray = cost, seen: list[int] = seen) -> np.ndarray:
            seen.extend(idx.tolist())
            return cost[idx]

        k = argmin_with_lower_bound(bound, f, chunk=16)
        if np.all(np.isinf(cost)):
            assert k is None
        else:
            assert k is not None and cost[k] == cost[np.argmin(cost)]
        assert len(seen) == len(set(seen)) <= n
        if trial % 2:
            evaluated, offered = evaluated + len(seen), offered + n
    assert evaluated < 0.5 * offered
    assert argmin_with_lower_bound(np.zeros(0), lambda idx: np.zeros(len(idx))) is None


def test_robot_at_rest_near_its_goal_facing_away_turns_back_to_it() -> None:
    """0.2 m short of its goal, at rest and facing away: linearised around rest the model could only
    drive it along its heading; the planner switches its nominal to the turn-and-go rollout."""
    s = scen([{"id": "r", "radius": 0.08, "start": [0.0, 0.0, 1.5708], "goal": [0.0, -0.2]}])
    p = make_planner(s)
    assert isinstance(p, MilpPlanner)
    p.last_plan = Plan.at_rest(s.ids, 0.0, p.dt, p.settings.horizon, s.starts)
    res = p.plan(0.0, s.starts)
    assert res.status.is_new_plan
    end = res.plan.states[0, -1, :2]
    assert float(np.linalg.norm(end - [0.0, -0.2])) < 0.02
    assert res.stats["nominal_switched"] == 1.0


@pytest.mark.parametrize("kind", ["milp", "ccilq"])
def test_goals_closer_than_the_margins_allow_are_still_reached(kind: str) -> None:
    """Goals 0.205 m apart (d_min 0.2 m, margins 2 x 15 mm): near their goals the pair keeps only the
    margin the goals leave, so both arrive (the MILP within 5 mm), never closer than d_min. (The CCILQ
    end-game is looser, turning on the spot for a while within 10-20 mm of its goal, so it gets the
    default 0.02 m tolerance.)"""
    from formation_planner.sim import simulate

    robots = [
        {"id": "a", "radius": 0.08, "start": [1.0, 0.4, 3.1416], "goal": [-0.5, 0.1025]},
        {"id": "b", "radius": 0.08, "start": [1.0, -0.4, 3.1416], "goal": [-0.5, -0.1025]},
    ]
    s = scen(robots, d_min=0.2, sim={"goal_tolerance": 0.005 if kind == "milp" else 0.02, "t_max": 40.0})
    res = simulate(s, kind=kind)
    assert res.reached, res.final_errors
    assert res.figures.min_robot_distance_m >= 0.2 - 1e-3
    assert res.figures.collisions == 0
