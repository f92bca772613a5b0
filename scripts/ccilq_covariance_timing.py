#!/usr/bin/env python3
"""Per-replan cost of the CCILQ planner under each covariance model (``driver`` / ``game``).

    python scripts/ccilq_covariance_timing.py [--scenarios seed_3 diamond_1] [--models game driver]
                                              [--t-max 20] [--deterministic]

Runs each scenario closed loop in the simulator (``formation_planner.sim.simulate``, the planner in
process, no worker) once per model, alternating models per scenario, and prints for the warm replans
(all but the cold first one): the solver's wall time (median, p95), the whole replan's (median, p95,
max), the time spent in the chance constraints' moments per replan, the mean inner iterations, the
statuses, and whether the scenario was reached. ``--deterministic`` uses the work limits instead of
the wall-clock ones (the same work per replan whatever the load; the default is the real-time mode).
Timings are wall-clock: on a shared machine they move with its load (the script prints it).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from pathlib import Path

import numpy as np

from formation_planner.ccilq_planner import CcilqPlanner
from formation_planner.exceptions import FormationError
from formation_planner.scenario import load_scenario
from formation_planner.sim import simulate

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenarios", nargs="+", default=["seed_3", "diamond_1"])
    p.add_argument("--models", nargs="+", choices=("driver", "game"), default=["game", "driver"])
    p.add_argument("--t-max", type=float, default=20.0, help="simulated seconds per run")
    p.add_argument("--deterministic", action="store_true")
    args = p.parse_args(argv)
    if not args.t_max > 0:
        p.error(f"--t-max must be > 0, got {args.t_max}")
    load = os.getloadavg()
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores")
    for name in args.scenarios:
        path = Path(name) if name.endswith(".yaml") else ROOT / "config" / "scenarios" / f"{name}.yaml"
        try:
            scen = load_scenario(path)
        except FormationError as ex:
            print(f"ccilq_covariance_timing: {ex}", file=sys.stderr)
            return 2
        for model in args.models:
            st = dataclasses.replace(
                scen.planner.ccilq, covariance_model=model, deterministic=args.deterministic
            )
            res = simulate(
                scen, planner=CcilqPlanner(scen, st), settings=dataclasses.replace(scen.sim, t_max=args.t_max)
            )
            warm = [r for r in res.replans if r.stats.get("cold", 1.0) == 0.0 and "solver_s" in r.stats]
            if not warm:
                print(f"{scen.name} {model}: no warm replan with a solve")
                continue
            sol = np.array([r.stats["solver_s"] for r in warm]) * 1e3
            tot = np.array([r.solve_ms for r in warm])
            mom = np.array([r.stats.get("moments_ms", 0.0) for r in warm])
            its = np.array([r.stats.get("iterations", 0.0) for r in warm])
            print(
                f"{scen.name} {model}: reached {res.reached} at {res.t_end:.1f} s; {len(warm)} warm replans: "
                f"solver median {np.median(sol):.1f} p95 {np.percentile(sol, 95):.1f} ms; replan median "
                f"{np.median(tot):.1f} p95 {np.percentile(tot, 95):.1f} max {tot.max():.1f} ms; moments "
                f"{mom.mean():.2f} ms/replan; iterations {its.mean():.2f}; {res.status_counts()}",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
