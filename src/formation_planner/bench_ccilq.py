"""The CCILQ benchmark: the seed's four formations and its obstacle scenarios, closed loop to the goals.

Entry points
------------
:func:`ccilq_cases`
    ``(name, Scenario)`` for the four formations of the seed's §2.4 (``config/scenarios/ccilq_*.yaml``:
    line 2, triangle 3, diamond 4, square 4) and the seed's obstacle scenarios (``seed_1..4``, and the
    appendix's ``line_1..3`` and ``diamond_1..3``).
:func:`run_ccilq_case`
    One closed-loop run with :class:`~formation_planner.ccilq_planner.CcilqPlanner`, summarised in the
    case format of the MILP benchmark plus the cold convergence figures.
:func:`main`
    ``python -m formation_planner.bench_ccilq --json FILE`` (what ``formation-bench --planner ccilq``
    runs through :func:`ccilq_cases` and :func:`run_ccilq_case`).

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

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

from .bench import run_case
from .ccilq_planner import CcilqPlanner
from .exceptions import FormationError, ScenarioError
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


def run_ccilq_case(name: str, scenario: Scenario) -> dict[str, Any]:
    """Run ``scenario`` closed loop with the CCILQ planner and summarise it in the case format (that of
    :func:`formation_planner.bench.run_case`, plus the cold convergence figures)."""
    wall0 = time.perf_counter()
    cold = cold_solves(scenario)
    conv = sorted(c[0] for c in cold)
    median_conv = conv[len(conv) // 2]
    rep = min(cold, key=lambda c: abs(c[0] - median_conv) if math.isfinite(c[0]) else math.inf)
    case = run_case(scenario, PlannerKind.CCILQ)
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


def _line(c: dict[str, Any]) -> str:
    seed = c.get("seed_converge_s")
    return (
        f"| {c['name']} | {c['robots']} | {c['obstacles']} | {c['converge_s']:.3f} | {c['iterations']} | "
        f"{'-' if seed is None else f'{seed:.0f}'} | {c['median_ms']:.1f} | {c['p95_ms']:.1f} | "
        f"{c['max_ms']:.1f} | {c['total_s']:.1f} | {'yes' if c['reached'] else 'NO'} | {c['collisions']} |"
    )


def table(cases: list[dict[str, Any]]) -> str:
    """A Markdown table of the cases."""
    head = (
        "| case | robots | obstacles | cold converge s | iterations | seed s | median ms | "
        "p95 ms | max ms | time to goals s | reached | collisions |"
    )
    return "\n".join([head, "|---" * 12 + "|", *(_line(c) for c in cases)])


def main(argv: list[str] | None = None) -> int:
    """``python -m formation_planner.bench_ccilq --json FILE [--only NAME ...] [--quiet]``."""
    p = argparse.ArgumentParser(prog="bench_ccilq", description="CCILQ formation benchmark, closed loop")
    p.add_argument("--json", required=True, help="output JSON file ({'cases': [...]})")
    p.add_argument("--only", nargs="*", default=None, help="only these case names")
    p.add_argument("--quiet", action="store_true", help="no per-case lines")
    args = p.parse_args(argv)
    cases: list[dict[str, Any]] = []
    try:
        for name, scen in ccilq_cases():
            if args.only and name not in args.only:
                continue
            c = run_ccilq_case(name, scen)
            cases.append(c)
            if not args.quiet:
                print(_line(c), flush=True)
    except FormationError as ex:
        print(f"bench_ccilq: {ex}", file=sys.stderr)
        return 2
    out = Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"cases": cases}, indent=1))
    print(table(cases))
    return 0


if __name__ == "__main__":
    sys.exit(main())
