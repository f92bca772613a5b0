#!/usr/bin/env python3
"""Closed-loop runs of both planners on random scenarios that no test or benchmark has seen.

    python scripts/random_sweep.py [--seed 1] [--scenarios 12] [--planners milp,ccilq]
                                   [--layout columns|scattered|crossing|moving] [--json FILE]

With ``--layout columns`` (the default) each scenario draws: an arena of 5-7 m x 2.4-3.6 m; 2-5
robots starting in a column at the right edge, facing -x; 0-4 obstacles (random convex polygons of
3-6 vertices, or rotated boxes) between the start and goal columns; goals at random heights at the
left edge, or a named formation (line, column, triangle, diamond, square, V) for 3 or more robots;
v_max 0.2-0.35 m/s. Draws that the scenario model rejects (a start or goal inside an obstacle, robots
closer than d_min) are skipped.
With ``--layout scattered`` the starts (with random headings) and the goals are drawn anywhere in the
arena, clear of the obstacles by 0.15 m beyond the largest body radius and 0.35 m from each other,
so robots cross, swap and start facing away from their goals; obstacles are anywhere too; robot
radii are 0.06-0.10 m and ``d_min`` is 1.1-1.6 times two of the largest.
With ``--layout crossing`` the draws are those of :mod:`formation_planner.crossing` (the reliability
sweep's): one or two walls across the arena, each with 1-3 passages 0.35-0.6 m wide, 3-6 robots
with random headings and goals anywhere, at least two of them crossing a wall.
With ``--layout moving`` the draws are :func:`formation_planner.crossing.moving_scenario` (the
reliability sweep's ``moving`` group): 2-5 robots crossing the arena left to right and 1-3 boxes or
discs moving at 0.1-0.4 m/s, each timed to cross a robot's straight way when the robot would be there;
runs are judged against where each obstacle is at every instant.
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
from formation_planner.crossing import crossing_scenario, moving_scenario
from formation_planner.exceptions import ScenarioError
from formation_planner.geometry import ConvexPolygon, signed_distance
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


def _clear_point(
    rng: np.random.Generator, W: float, H: float, polys: list[ConvexPolygon], taken: list[list[float]]
) -> list[float] | None:
    """A point 0.3 m inside the arena, 0.25 m clear of every obstacle (0.15 m beyond the largest body
    radius) and 0.35 m from ``taken``."""
    for _ in range(200):
        p = [float(rng.uniform(-W + 0.3, W - 0.3)), float(rng.uniform(-H + 0.3, H - 0.3))]
        if any(math.dist(p, q) < 0.35 for q in taken):
            continue
        pt = np.array([p])
        if all(signed_distance(pt, poly)[0] > 0.10 + 0.15 for poly in polys):
            return p
    return None


def scattered_scenario(rng: np.random.Generator, name: str) -> dict[str, Any] | None:
    """Starts, headings, goals and obstacles anywhere (None when the draw leaves no room)."""
    W, H = rng.uniform(2.0, 3.5), rng.uniform(1.2, 1.8)
    n, m = int(rng.integers(2, 6)), int(rng.integers(0, 5))
    obstacles = [
        {"vertices": random_polygon(rng, rng.uniform(-W + 0.8, W - 0.8), rng.uniform(-H + 0.5, H - 0.5))}
        for _ in range(m)
    ]
    try:
        polys = [ConvexPolygon.from_vertices(o["vertices"]) for o in obstacles]
    except ValueError:
        return None
    starts: list[list[float]] = []
    goals: list[list[float]] = []
    for _ in range(n):
        a, b = _clear_point(rng, W, H, polys, starts), _clear_point(rng, W, H, polys, goals)
        if a is None or b is None:
            return None
        starts.append(a)
        goals.append(b)
    radii = [round(float(rng.uniform(0.06, 0.10)), 3) for _ in range(n)]
    robots = [
        {"id": f"r{j}", "radius": rad, "start": [*a, float(rng.uniform(-math.pi, math.pi))], "goal": b}
        for j, (a, b, rad) in enumerate(zip(starts, goals, radii, strict=True))
    ]
    d_min = round(2 * max(radii) * float(rng.uniform(1.1, 1.6)), 3)
    return {
        "name": name,
        "arena": {"x": [-W, W], "y": [-H, H]},
        "robots": robots,
        "obstacles": obstacles,
        "formation": {"leader": "r0"},
        "weights": {"goal": 0.35, "smooth": 0.45, "ref": 0.1, "leader": 0.1},
        "limits": {"v_max": rng.uniform(0.2, 0.35), "omega_max": 2.0},
        "d_min": d_min,
        "sim": {"t_max": 90.0},
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="random_sweep", description=__doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--scenarios", type=int, default=12)
    p.add_argument("--planners", default="milp,ccilq", help="comma-separated planner kinds")
    p.add_argument("--layout", choices=("columns", "scattered", "crossing", "moving"), default="columns")
    p.add_argument("--json", default=None, help="write the cases and scenario data here")
    args = p.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    kinds = [k for k in args.planners.split(",") if k]
    out: list[dict[str, Any]] = []
    failures = made = draws = 0
    while made < args.scenarios and draws < 50 * args.scenarios:
        prefix = {"columns": "rand", "scattered": "scat", "crossing": "cross", "moving": "mov"}[args.layout]
        name = f"{prefix}_{args.seed}_{draws}"
        if args.layout == "columns":
            drawn = random_scenario(rng, name)
        elif args.layout == "scattered":
            drawn = scattered_scenario(rng, name)
        elif args.layout == "moving":
            drawn = moving_scenario(rng, name)
        else:
            drawn = crossing_scenario(rng, name)
        draws += 1
        if drawn is None:
            continue
        data = drawn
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
