"""Benchmark scenarios and runs: the seed's Fig. 14 grid (robots 1–4 x obstacles 1–3), a scale row
(8 robots, 6 obstacles) and an ablation of the MILP planner's speed-ups, closed loop to the goals.

Entry points
------------
:func:`grid_scenario`
    The benchmark scenario with ``n_robots`` robots and ``n_obstacles`` obstacles.
:func:`run_case`
    One closed-loop run, summarised in the benchmark's case format.
:data:`SEED_FIG14_S`
    What the seed publishes of Fig. 14 in its text.

Case format (``formation-bench --json``)::

    {"planner", "name", "robots", "obstacles", "replans", "median_ms", "p95_ms", "max_ms",
     "total_s", "reached", "collisions", "min_obstacle_clearance_m", "min_robot_distance_m",
     "status_counts", "variant", "wall_s", "figures"}

``total_s`` is the simulated time to the goals (or to the time limit). ``figures`` is
:meth:`formation_planner.metrics.RunFigures.to_dict` of the run's report: every figure recomputed from
the raw trajectories (reached, arrival time, clearances, formation error, collision judgement,
compute per step); ``reached`` and the two clearances above are taken from it. ``collisions`` is the
simulator's own count of samples closer than 1 mm beyond the limits (stricter than the sweep's rule).
:func:`run_orca_case` gives the ORCA baseline's run in the same format (``planner: "orca"``).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

from .metrics import report_figures
from .planner import MilpPlanner, Planner, make_planner
from .scenario import Scenario, scenario_from_dict
from .settings import MilpSettings, PlannerKind
from .sim import report_dict, simulate

#: Starts and goals of the grid (those of the acceptance's naive reference, ref_milp.py: the seed's
#: triangle plus a fourth robot), then four more for the scale row.
GRID_STARTS = [
    (3.0, 0.41),
    (3.0, -0.14),
    (2.5, 0.14),
    (2.5, 0.69),
    (3.0, -0.69),
    (2.5, -0.41),
    (3.0, 0.96),
    (2.5, -0.96),
]
GRID_GOALS = [
    (-2.5, 0.41),
    (-2.5, -0.14),
    (-3.0, 0.14),
    (-3.0, 0.69),
    (-2.5, -0.69),
    (-3.0, -0.41),
    (-2.5, 0.96),
    (-3.0, -0.96),
]

#: The seed's three obstacles (read from its garbled L, b matrices: see config/scenarios/seed_2.yaml),
#: then three more convex polygons for the scale row (a triangle, a hexagon, a slanted quadrilateral).
GRID_OBSTACLES: list[list[list[float]]] = [
    [[1.0, -0.4], [2.0, -0.4], [2.0, 0.6], [1.0, 0.6]],
    [[-2.0, -0.95], [-1.0, -0.95], [-1.0, 0.0], [-2.0, 0.0]],
    [[-2.0, 0.3], [-1.0, 0.3], [-1.0, 1.2], [-2.0, 1.2]],
    [[-0.2, 0.75], [0.35, 1.05], [-0.2, 1.25]],
    [[0.0, -1.2], [0.3, -1.05], [0.3, -0.75], [0.0, -0.6], [-0.3, -0.75], [-0.3, -1.05]],
    [[0.1, -0.15], [0.45, -0.05], [0.4, 0.3], [0.05, 0.2]],
]

#: Fig. 14 of the seed is a heat map whose cells the text does not give, except its maximum:
#: 98.3 s for 4 robots and 3 obstacles (one full-horizon Gurobi solve, not a replan).
SEED_FIG14_S: dict[tuple[int, int], float] = {(4, 3): 98.3}


def grid_scenario(n_robots: int, n_obstacles: int) -> Scenario:
    """Benchmark scenario: the first ``n_robots`` starts/goals, the first ``n_obstacles`` obstacles."""
    if not 1 <= n_robots <= len(GRID_STARTS):
        raise ValueError(f"the grid has 1..{len(GRID_STARTS)} robots, got {n_robots}")
    if not 0 <= n_obstacles <= len(GRID_OBSTACLES):
        raise ValueError(f"the grid has 0..{len(GRID_OBSTACLES)} obstacles, got {n_obstacles}")
    data: dict[str, Any] = {
        "name": f"grid_{n_robots}r_{n_obstacles}o",
        "arena": {"x": [-3.5, 3.5], "y": [-1.5, 1.5]},
        "robots": [
            {
                "id": f"jetbot{i + 1}",
                "radius": 0.08,
                "start": [*GRID_STARTS[i], math.pi],
                "goal": list(GRID_GOALS[i]),
            }
            for i in range(n_robots)
        ],
        "obstacles": [{"vertices": v} for v in GRID_OBSTACLES[:n_obstacles]],
        "formation": {"leader": "jetbot1"},
        "weights": {"goal": 0.35, "smooth": 0.45, "ref": 0.1, "leader": 0.1},
        "limits": {"v_max": 0.3, "omega_max": 2.0},
        "d_min": 0.2,
        "sim": {"t_max": 90.0},
    }
    if n_robots > 4:
        # The scale row's target is p95 <= 250 ms: give it a budget of that order (the default,
        # 65 ms, suits the 4-robot real-time target).
        data["planner"] = {"milp": {"time_limit": 0.2, "improve_time_limit": 0.06}}
    return scenario_from_dict(data)


#: MILP variants of the ablation: each adds one idea to the previous one.
ABLATION: list[tuple[str, dict[str, Any]]] = [
    ("highs, no pruning, no warm start", {"prune": False, "warm_start": False, "improve": "highs"}),
    ("+ pruning (trust region, decision band)", {"prune": True, "warm_start": False, "improve": "highs"}),
    ("+ warm-start LP, no improvement", {"prune": True, "warm_start": True, "improve": "none"}),
    ("+ local search (default)", {}),
    ("+ HiGHS branch-and-cut instead of local search", {"improve": "highs"}),
]


def make_variant(scenario: Scenario, kind: PlannerKind, overrides: dict[str, Any] | None) -> Planner:
    """A planner of ``kind``; for the MILP, ``overrides`` replace fields of its settings."""
    if kind is PlannerKind.MILP and overrides:
        base: MilpSettings = scenario.planner.milp
        return MilpPlanner(scenario, dataclasses.replace(base, **overrides))
    return make_planner(scenario, kind)


def case_from_report(
    report: dict[str, Any],
    scenario: Scenario,
    variant: str = "default",
    collisions: int | None = None,
    wall_s: float | None = None,
) -> dict[str, Any]:
    """A run's ``report.json`` mapping summarised in the case format, its figures recomputed from the
    raw trajectories (:func:`formation_planner.metrics.report_figures`)."""
    fig = report_figures(report, scenario.sim.goal_tolerance)
    ms = fig.compute_ms
    summary = report.get("summary", {})
    return {
        "planner": str(report["planner"]),
        "name": scenario.name,
        "variant": variant,
        "robots": len(scenario.robots),
        "obstacles": len(scenario.obstacles),
        "replans": fig.replans,
        "median_ms": round(ms["median"], 3) if ms["median"] is not None else None,
        "p95_ms": round(ms["p95"], 3) if ms["p95"] is not None else None,
        "max_ms": round(ms["max"], 3) if ms["max"] is not None else None,
        "total_s": round(fig.t_end_s, 2),
        "reached": fig.reached,
        "collisions": int(summary.get("collisions", 0) if collisions is None else collisions),
        "min_obstacle_clearance_m": None
        if fig.min_obstacle_clearance_m is None
        else round(fig.min_obstacle_clearance_m, 4),
        "min_robot_distance_m": None
        if fig.min_robot_distance_m is None
        else round(fig.min_robot_distance_m, 4),
        "status_counts": fig.status_counts,
        "wall_s": round(float(summary.get("wall_s", 0.0) if wall_s is None else wall_s), 2),
        "figures": fig.to_dict(),
    }


def _write_run(report: dict[str, Any], view: Any, out_dir: str | Path | None, gif: bool) -> None:
    if out_dir is None:
        return
    from .outputs import write_outputs

    write_outputs(report, view, Path(out_dir) / f"{report['scenario']}_{report['planner']}", gif=gif)


def run_case(
    scenario: Scenario,
    kind: PlannerKind | str = PlannerKind.MILP,
    variant: str = "default",
    overrides: dict[str, Any] | None = None,
    out_dir: str | Path | None = None,
    gif: bool = False,
) -> dict[str, Any]:
    """Run ``scenario`` closed loop and summarise it in the case format.

    With ``out_dir``, the run's ``report.json`` and ``trajectories.png`` (and, with ``gif``, its
    ``animation.gif``) go to ``out_dir/<scenario>_<planner>/``.
    """
    k = PlannerKind(kind)
    planner = make_variant(scenario, k, overrides)
    res = simulate(scenario, planner)
    report = report_dict(res)
    if out_dir is not None:
        from .outputs import run_view

        _write_run(report, run_view(res), out_dir, gif)
    return case_from_report(report, scenario, variant, res.figures.collisions, res.wall_s)


def run_orca_case(scenario: Scenario, out_dir: str | Path | None = None, gif: bool = False) -> dict[str, Any]:
    """Run ``scenario`` closed loop with the ORCA baseline (:mod:`formation_planner.baseline`) and
    summarise it in the case format (``planner: "orca"``)."""
    from .baseline import baseline_report_dict, baseline_run_view, simulate_orca

    res = simulate_orca(scenario)
    report = baseline_report_dict(res)
    if out_dir is not None:
        _write_run(report, baseline_run_view(res), out_dir, gif)
    return case_from_report(report, scenario, "default", res.figures.collisions, res.wall_s)
