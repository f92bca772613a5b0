"""The deadline planner: a frozen or dead solver process still gives a verified plan every replan."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

from formation_planner.deadline import DeadlinePlanner
from formation_planner.plan import PlanStatus
from formation_planner.safety import check_plan
from formation_planner.scenario import Scenario, scenario_from_dict


def _scenario() -> Scenario:
    return scenario_from_dict(
        {
            "name": "deadline",
            "arena": {"x": [-2.0, 2.0], "y": [-1.0, 1.0]},
            "robots": [
                {"id": "a", "radius": 0.08, "start": [-1.5, 0.3, 0.0], "goal": [1.5, 0.3]},
                {"id": "b", "radius": 0.08, "start": [-1.5, -0.3, 0.0], "goal": [1.5, -0.3]},
            ],
            "obstacles": [{"vertices": [[-0.2, -0.15], [0.2, -0.15], [0.2, 0.15], [-0.2, 0.15]]}],
            "d_min": 0.2,
        }
    )


def _wait_ready(dp: DeadlinePlanner, sc: Scenario, t_max: float = 90.0) -> None:
    """Replan until the solver process answers (its imports take a few seconds)."""
    end = time.monotonic() + t_max
    while time.monotonic() < end:
        res = dp.plan(0.0, sc.starts)
        if res.status in (PlanStatus.OPTIMAL, PlanStatus.FEASIBLE):
            return
        time.sleep(0.2)
    raise AssertionError("the solver process never answered")


def _safe_and_moving(res: object, sc: Scenario, poses: np.ndarray) -> None:
    plan = res.plan  # type: ignore[attr-defined]
    assert np.allclose(plan.states[:, 0], poses)
    assert not check_plan(plan, sc.radii, sc.obstacles, sc.arena, sc.d_min)
    assert np.all(plan.states[:, -1, 0] > poses[:, 0] + 0.1)  # both robots move on towards their goals


def test_a_frozen_then_killed_solver_still_gives_verified_moving_plans() -> None:
    sc = _scenario()
    dp = DeadlinePlanner(sc, "milp", deadline=0.2)
    try:
        _wait_ready(dp, sc)
        assert dp._proc is not None
        pid = dp._proc.pid
        os.kill(pid, signal.SIGSTOP)  # the solver hangs mid-replan
        try:
            for k in range(3):
                t0 = time.monotonic()
                res = dp.plan(0.1 * k, sc.starts)
                waited = time.monotonic() - t0
                assert res.status is PlanStatus.REACTIVE and "deadline" in res.message
                assert waited < 0.2 + 2.0  # loose: the deadline, plus the reactive plan on a loaded machine
                _safe_and_moving(res, sc, sc.starts)
        finally:
            os.kill(pid, signal.SIGCONT)
        os.kill(pid, signal.SIGKILL)  # the solver dies: the next replans restart it and stay safe
        dp._proc.wait(timeout=10)
        res = dp.plan(1.0, sc.starts)
        assert res.status is PlanStatus.REACTIVE
        _safe_and_moving(res, sc, sc.starts)
        assert dp.worker_restarts == 1 and dp._proc.pid != pid
        _wait_ready(dp, sc)  # the new process answers
        assert dp.deadline_misses >= 4
    finally:
        dp.close()
    assert dp._proc is not None and dp._proc.poll() is not None  # no solver process left behind


def test_bad_goals_are_refused_by_the_deadline_planner_too() -> None:
    from formation_planner.exceptions import ScenarioError

    sc = _scenario()
    dp = DeadlinePlanner(sc, "milp", deadline=0.2)
    try:
        with pytest.raises(ScenarioError, match="inside obstacle"):
            dp.set_goals({"a": (0.0, 0.0)})
        dp.set_goals({"a": (1.5, 0.6)})
        assert dp.scenario.robot("a").goal == (1.5, 0.6)
    finally:
        dp.close()
