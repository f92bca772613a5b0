"""The CCILQ benchmark: the seed's four formations and its obstacle scenarios, closed loop to the goals.

Entry points
------------
:func:`ccilq_cases`
    ``(name, Scenario)`` for the four formations of the seed's §2.4 (``config/scenarios/ccilq_*.yaml``:
    line 2, triangle 3, diamond 4, square 4) and the seed's obstacle scenarios (``seed_1..4``, and the
    appendix's ``line_1..3`` and ``diamond_1..3``).
:func:`shipped_scenarios`
    ``(name, Scenario)`` of every ``config/scenarios/*.yaml`` and ``config/scenarios/dynamic/*.yaml``
    (the ORCA benchmark's set).
:func:`run_ccilq_case`
    One closed-loop run with :class:`~formation_planner.ccilq_planner.CcilqPlanner`, summarised in the
    case format of the MILP benchmark plus the cold convergence figures.

``formation-bench --planner ccilq`` (:mod:`formation_planner.cli.bench`) runs these, and each scenario
also with the MILP planner, side by side.

Case format::

    {"planner": "ccilq", "name", "variant", "robots", "obstacles", "replans", "median_ms", "p95_ms",
     "max_ms", "total_s", "reached", "collisions", "min_obstacle_clearance_m", "min_robot_distance_m",
     "status_counts", "converge_s", "converge_runs_s", "iterations", "cold_status", "horizon",
     "seed_converge_s", "wall_s"}

``total_s`` is the simulated time to the goals. ``converge_s`` is the median over
``COLD_REPEATS`` fresh cold solves from the start poses of the wall time from the solver's start to
convergence (inner step below tolerance and every chance-constraint residual <= 1e-3 m); ``inf`` when a
solve did not converge within the cold budget. ``iterations`` are the inner iterations of such a
solve. ``median_ms``/``p95_ms``/``max_ms`` are over every replan of the run (the first one cold).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

from .bench import run_case
from .ccilq_planner import CcilqPlanner
from .exceptions import ScenarioError
from .scenario import Scenario, load_scenario
from .settings import PlannerKind

#: Where the scenario files live (the project checkout; the package is installed editable).
SCENARIO_DIR = Path(__file__).resolve().parents[2] / "config" / "scenarios"

#: The seed's CCILQ formations (§2.4) and its obstacle scenarios (§4.1 and the appendix).
FORMATIONS = ("ccilq_line", "ccilq_triangle", "ccilq_diamond", "ccilq_square")
OBSTACLE_SCENARIOS = (
    "seed_1",
    "seed_2",
    "seed_3",
    "seed_4",
    "line_1",
    "line_2",
    "line_3",
    "diamond_1",
    "diamond_2",
    "diamond_3",
)

#: What the seed reports for CCILQ (§2.4): average convergence time per formation, s.
SEED_CONVERGE_S = {"ccilq_line": 8.0, "ccilq_triangle": 45.0, "ccilq_diamond": 92.0, "ccilq_square": 110.0}

#: Cold solves per case for ``converge_s`` (the median is reported; the machine's load is noisy).
COLD_REPEATS = 3


def ccilq_cases(directory: Path | str | None = None) -> list[tuple[str, Scenario]]:
    """The benchmark's scenarios, formations first.

    Raises
    ------
    ScenarioError
        When a scenario file is missing or invalid (the message names it).
    """
    d = Path(directory) if directory is not None else SCENARIO_DIR
    out = []
    for name in (*FORMATIONS, *OBSTACLE_SCENARIOS):
        path = d / f"{name}.yaml"
        if not path.exists():
            raise ScenarioError(f"benchmark scenario {path} is missing (run from a project checkout)")
        out.append((name, load_scenario(path)))
    return out


def shipped_scenarios(directory: Path | str | None = None) -> list[tuple[str, Scenario]]:
    """``(name, Scenario)`` of every ``config/scenarios/*.yaml`` (then ``dynamic/*.yaml``), sorted by
    name (the ORCA benchmark's and the reliability sweep's set).

    Raises
    ------
    ScenarioError
        When the directory has no scenario or a file is invalid (the message names it).
    """
    d = Path(directory) if directory is not None else SCENARIO_DIR
    files = sorted(d.glob("*.yaml")) + sorted((d / "dynamic").glob("*.yaml"))
    if not files:
        raise ScenarioError(f"no scenario files in {d} (run from a project checkout)")
    return [(f.stem, load_scenario(f)) for f in files]


def cold_solves(scenario: Scenario, repeats: int = COLD_REPEATS) -> list[tuple[float, int, str]]:
    """``(converge_s, iterations, status)`` of ``repeats`` cold first solves from the start poses, each
    with a fresh planner (``converge_s`` is ``inf`` when the solve did not converge)."""
    runs = []
    for _ in range(repeats):
        planner = CcilqPlanner(scenario)
        planner.plan(0.0, scenario.starts)
        res = planner.last_result
        if res is None:  # the set-up used up the budget: no solve at all
            runs.append((math.inf, 0, "no_solve"))
            continue
        runs.append(
            (res.converge_s if res.converge_s is not None else math.inf, res.iterations, res.status.value)
        )
    return runs


def run_ccilq_case(
    name: str, scenario: Scenario, out_dir: str | Path | None = None, gif: bool = False
) -> dict[str, Any]:
    """Run ``scenario`` closed loop with the CCILQ planner and summarise it in the case format (that of
    :func:`formation_planner.bench.run_case`, plus the cold convergence figures); ``out_dir`` and
    ``gif`` as there."""
    wall0 = time.perf_counter()
    cold = cold_solves(scenario)
    conv = sorted(c[0] for c in cold)
    median_conv = conv[len(conv) // 2]
    rep = min(cold, key=lambda c: abs(c[0] - median_conv) if math.isfinite(c[0]) else math.inf)
    case = run_case(scenario, PlannerKind.CCILQ, out_dir=out_dir, gif=gif)
    case.update(
        {
            "name": name,
            "converge_s": round(median_conv, 4) if math.isfinite(median_conv) else math.inf,
            "converge_runs_s": [round(c[0], 4) if math.isfinite(c[0]) else math.inf for c in cold],
            "iterations": int(rep[1]),
            "cold_status": rep[2],
            "horizon": scenario.planner.ccilq.horizon,
            "seed_converge_s": SEED_CONVERGE_S.get(name),
            "wall_s": round(time.perf_counter() - wall0, 2),
        }
    )
    return case
