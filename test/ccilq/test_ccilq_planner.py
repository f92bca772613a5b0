"""The receding-horizon CCILQ planner behind the planner interface: goals reached, plans verified,
honest statuses, safe fallback under a tiny time limit."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest

from formation_planner.ccilq_planner import CcilqPlanner
from formation_planner.dynamics import rollout
from formation_planner.plan import PlanStatus
from formation_planner.planner import make_planner
from formation_planner.safety import check_plan
from formation_planner.scenario import Scenario, scenario_from_dict
from formation_planner.settings import PlannerKind
from formation_planner.sim import simulate


def small_scenario(**planner: Any) -> Scenario:
    """Two robots passing a box on either side to goals 1.7 m ahead (a few seconds of simulated time)."""
    return scenario_from_dict(
        {
            "name": "ccilq_small",
            "arena": {"x": [-1.0, 3.0], "y": [-1.5, 1.5]},
            "robots": [
                {"id": "a", "radius": 0.08, "start": [0.0, 0.25, 0.0], "goal": [1.7, 0.3]},
                {"id": "b", "radius": 0.08, "start": [0.0, -0.3, 0.0], "goal": [1.7, -0.3]},
            ],
            "obstacles": [{"vertices": [[0.7, -0.15], [1.0, -0.15], [1.0, 0.15], [0.7, 0.15]]}],
            "formation": {"leader": "a"},
            "d_min": 0.2,
            "planner": {"kind": "ccilq", "ccilq": {"deterministic": "time_limit" not in planner, **planner}},
            "sim": {"t_max": 25.0},
        }
    )


def test_make_planner_dispatches_the_ccilq_kind() -> None:
    scen = small_scenario()
    pl = make_planner(scen)
    assert isinstance(pl, CcilqPlanner)
    assert pl.kind is PlannerKind.CCILQ
    assert pl.dt == scen.planner.ccilq.dt
    assert isinstance(make_planner(scen, "ccilq"), CcilqPlanner)


def test_small_scenario_reaches_its_goals_with_verified_consistent_plans() -> None:
    scen = small_scenario()
    res = simulate(scen)
    assert res.reached
    assert res.figures.collisions == 0
    assert res.figures.min_obstacle_clearance_m > 0.0
    assert res.figures.min_robot_distance_m >= scen.d_min
    new = [r for r in res.replans if r.status.is_new_plan]
    assert len(new) >= 0.8 * len(res.replans)
    for rec in new[::5]:
        plan = rec.plan
        # every new plan is collision-free on raw geometry and the exact Euler rollout of its inputs
        assert check_plan(plan, scen.radii, scen.obstacles, scen.arena, scen.d_min, tol=1e-6) == []
        assert plan.states == pytest.approx(rollout(plan.states[:, 0], plan.inputs, plan.dt), abs=1e-9)
        assert np.all(plan.inputs[..., 0] <= scen.limits.v_max + 1e-12)
        assert np.all(np.abs(plan.inputs[..., 1]) <= scen.limits.omega_max + 1e-12)
        for key in ("iterations", "outer_iterations", "max_residual", "converge_s"):
            assert key in rec.stats
    first = res.replans[0]
    assert first.stats["cold"] == 1.0 and res.replans[1].stats["cold"] == 0.0
    # OPTIMAL only when the solver converged to tolerance
    for rec in res.replans:
        if rec.status is PlanStatus.OPTIMAL:
            assert rec.stats["max_residual"] <= scen.planner.ccilq.residual_tolerance
            assert math.isfinite(rec.stats["converge_s"])


def test_tiny_time_limit_gives_the_reactive_mode_which_moves_every_robot_safely() -> None:
    scen = small_scenario(time_limit=1e-5, cold_time_limit=1e-5)
    pl = CcilqPlanner(scen)
    first = pl.plan(0.0, scen.starts)
    assert first.status is PlanStatus.REACTIVE
    assert np.allclose(first.plan.states[:, 0], scen.starts)
    assert check_plan(first.plan, scen.radii, scen.obstacles, scen.arena, scen.d_min, tol=1e-6) == []
    moved = np.linalg.norm(first.plan.states[:, -1, :2] - scen.starts[:, :2], axis=1)
    gain = np.linalg.norm(scen.starts[:, :2] - scen.goals, axis=1) - np.linalg.norm(
        first.plan.states[:, -1, :2] - scen.goals, axis=1
    )
    assert np.all(moved > 0.25) and np.all(gain > 0.25)
    # with a normal budget a plan is made; then the budget collapses again: reactive, from the poses
    pl.settings = dataclasses.replace(pl.settings, time_limit=0.2, cold_time_limit=1.0, deterministic=True)
    ok = pl.plan(0.0, scen.starts)
    assert ok.status in (PlanStatus.OPTIMAL, PlanStatus.FEASIBLE)
    pl.settings = dataclasses.replace(pl.settings, time_limit=1e-5, cold_time_limit=1e-5, deterministic=False)
    t = 0.35
    now = ok.plan.sample(t)
    fb = pl.plan(t, now)
    assert fb.status is PlanStatus.REACTIVE and fb.plan.t0 == t
    assert np.allclose(fb.plan.states[:, 0], now)
    assert check_plan(fb.plan, scen.radii, scen.obstacles, scen.arena, scen.d_min, tol=1e-6) == []


def test_new_goals_and_reset_make_the_next_solve_cold() -> None:
    scen = small_scenario()
    pl = CcilqPlanner(scen)
    pl.plan(0.0, scen.starts)
    assert pl.plan(0.1, scen.starts).stats["cold"] == 0.0
    pl.set_goals({"a": (1.5, 0.5)})
    assert pl.scenario.robot("a").goal == (1.5, 0.5)
    assert pl.plan(0.2, scen.starts).stats["cold"] == 1.0
    pl.reset()
    assert pl.last_plan is None
    assert pl.plan(0.3, scen.starts).stats["cold"] == 1.0
