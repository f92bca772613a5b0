#!/usr/bin/env python3
"""Closed-loop runs of both planners on random scenarios that no test or benchmark has seen.

    python scripts/random_sweep.py [--seed 1] [--scenarios 12] [--planners milp,ccilq] [--json FILE]

Each scenario draws: an arena of 5-7 m x 2.4-3.6 m; 2-5 robots starting in a column at the right
edge, facing -x; 0-4 obstacles (random convex polygons of 3-6 vertices, or rotated boxes) between the
start and goal columns; goals at random heights at the left edge, or a named formation (line,
column, triangle, diamond, square, V) for 3 or more robots; v_max 0.2-0.35 m/s. Draws that the
scenario model rejects (a start or goal inside an obstacle, robots closer than d_min) are skipped.
Every scenario runs with each planner through :func:`formation_planner.bench.run_case`; one line per
run (reached, collisions, replan times, clearances, statuses) and, with ``--json``, the cases and the
scenario data. Exit status 1 when any run did not reach its goals or collided.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from formation_planner.bench import run_case
from formation_planner.exceptions import ScenarioError
from formation_planner.scenario import scenario_from_dict

SHAPES = ("line", "column", "triangle", "diamond", "square", "V")


def random_polygon(rng: np.random.Generator, cx: float, cy: float) -> list[list[float]]:
    """A convex polygon around ``(cx, cy)``: 3-6 points on a circle, or (half the 4-point draws) a
    rotated box, m."""
    k = int(rng.integers(3, 7))
    r = rng.uniform(0.2, 0.5)
    angles = np.sort(rng.uniform(0.0, 2 * math.pi, k))
    if k == 4 and rng.random() < 0.5:
        w, h, a = rng.uniform(0.2, 0.8), rng.uniform(0.2, 0.6), rng.uniform(0.0, math.pi)
        corners = [(-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2)]
        c, s = math.cos(a), math.sin(a)
        return [[cx + x * c - y * s, cy + x * s + y * c] for x, y in corners]
    return [[cx + r * math.cos(t), cy + r * math.sin(t)] for t in angles]


def random_scenario(rng: np.random.Generator, name: str) -> dict[str, Any]:
    """One random scenario as the mapping a scenario file holds."""
    W, H = rng.uniform(2.5, 3.5), rng.uniform(1.2, 1.8)  # half sizes, m
    n, m = int(rng.integers(2, 6)), int(rng.integers(0, 5))
    obstacles = []
    for _ in range(m):
        cx, cy = rng.uniform(-W + 1.2, W - 1.2), rng.uniform(-H + 0.3, H - 0.3)
        obstacles.append({"vertices": random_polygon(rng, cx, cy)})
    shape = str(rng.choice(SHAPES))
    robots: list[dict[str, Any]] = []
    for j in range(n):
        y = -H + 0.35 + j * (2 * H - 0.7) / max(n - 1, 1)
        robots.append(
            {
                "id": f"r{j}",
                "radius": 0.08,
                "start": [W - 0.4 - 0.3 * (j % 2), y, math.pi],
                "goal": [-W + 0.4 + 0.3 * (j % 2), rng.uniform(-H + 0.3, H - 0.3)],
            }
        )
    formation: dict[str, Any] = {"leader": "r0"}
    if n >= 3 and rng.random() < 0.6:
        formation.update({"shape": shape, "spacing": 0.5, "heading": math.pi, "centre": [-W + 0.9, 0.0]})
        for r in robots:
            r.pop("goal")
    return {
        "name": name,
        "arena": {"x": [-W, W], "y": [-H, H]},
        "robots": robots,
        "obstacles": obstacles,
        "formation": formation,
        "weights": {"goal": 0.35, "smooth": 0.45, "ref": 0.1, "leader": 0.1},
        "limits": {"v_max": rng.uniform(0.2, 0.35), "omega_max": 2.0},
        "d_min": 0.2,
        "sim": {"t_max": 90.0},
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="random_sweep", description=__doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--scenarios", type=int, default=12)
    p.add_argument("--planners", default="milp,ccilq", help="comma-separated planner kinds")
    p.add_argument("--json", default=None, help="write the cases and scenario data here")
    args = p.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    kinds = [k for k in args.planners.split(",") if k]
    out: list[dict[str, Any]] = []
    failures = made = draws = 0
    while made < args.scenarios and draws < 50 * args.scenarios:
        data = random_scenario(rng, f"rand_{args.seed}_{draws}")
        draws += 1
        try:
            scen = scenario_from_dict(data)
        except ScenarioError:
            continue
        made += 1
        for kind in kinds:
            c = run_case(scen, kind)
            ok = c["reached"] and c["collisions"] == 0
            failures += not ok
            print(
                f"{'ok  ' if ok else 'FAIL'} {data['name']} {kind}: {len(scen.robots)} robots, "
                f"{len(scen.obstacles)} obstacles, reached {c['reached']}, collisions {c['collisions']}, "
                f"replan median {c['median_ms']:.1f} p95 {c['p95_ms']:.1f} max {c['max_ms']:.1f} ms, "
                f"clearance {c['min_obstacle_clearance_m']} m, distance {c['min_robot_distance_m']} m, "
                f"{c['status_counts']}",
                flush=True,
            )
            out.append({"case": c, "scenario": data})
    print(f"{made} scenarios x {len(kinds)} planners: {failures} runs unreached or colliding")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
