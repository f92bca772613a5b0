#!/usr/bin/env python3
"""Monte Carlo check of the CCILQ chance constraints: noisy closed-loop rollouts of a solved game.

    python scripts/montecarlo_ccilq.py [--scenario config/scenarios/seed_3.yaml] [--rollouts 4000]
                                       [--seed 0] [--alpha 0.001] [--clip]

Solves the planner's first (cold) problem of the scenario, then rolls the Euler unicycle with additive
Gaussian noise ``w ~ N(0, W)`` (the planner's noise model, seed eq. 5) out under the returned feedback
policy ``u = -K x + g`` (eq. 9), ``--rollouts`` times, and counts for every chance constraint (each
robot, obstacle and step: ``sd(p) >= c``; each pair and step: ``||p_i - p_j|| >= d``) how often it is
violated. Prints the worst rates with one-sided 95 % Clopper–Pearson upper bounds, and the number of
constraints whose rate exceeds epsilon/delta significantly (Clopper–Pearson lower bound at
``1 - alpha / m`` above the allowed rate, Bonferroni over the m constraints). Exit status 1 when there
is any.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

from formation_planner.ccilq import monte_carlo
from formation_planner.ccilq_planner import CcilqPlanner
from formation_planner.exceptions import FormationError
from formation_planner.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default=str(ROOT / "config" / "scenarios" / "seed_3.yaml"))
    p.add_argument("--rollouts", type=int, default=4000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--alpha", type=float, default=1e-3, help="family-wise error of the significance check")
    p.add_argument("--clip", action="store_true", help="saturate the policy's inputs at the limits")
    args = p.parse_args(argv)
    try:
        scen = load_scenario(args.scenario)
    except FormationError as ex:
        print(f"montecarlo_ccilq: {ex}", file=sys.stderr)
        return 2
    planner = CcilqPlanner(scen)
    planner.settings = dataclasses.replace(planner.settings, cold_time_limit=30.0)
    planner.plan(0.0, scen.starts)
    pb, res = planner.last_problem, planner.last_result
    assert pb is not None and res is not None
    print(
        f"scenario {scen.name}: {len(scen.robots)} robots, {len(scen.obstacles)} obstacles, horizon "
        f"{pb.horizon} x {pb.dt} s; solve {res.status.value} in {res.iterations} iterations, residual "
        f"{res.max_residual:.1e} m"
    )
    s = planner.settings
    print(
        f"noise W per robot and step: position std {s.noise_position} m, heading std {s.noise_heading} rad; "
        f"epsilon {pb.epsilon}, delta {pb.delta}"
    )
    rep = monte_carlo(pb, res, args.rollouts, np.random.default_rng(args.seed), clip_inputs=args.clip)
    up_o, up_p = rep.obstacle_bounds[1], rep.pair_bounds[1]
    print(f"{rep.n_rollouts} rollouts, {rep.n_constraints} chance constraints")
    if rep.obstacle_rates.size:
        i, o, k = np.unravel_index(int(np.argmax(rep.obstacle_rates)), rep.obstacle_rates.shape)
        print(
            f"  obstacles: worst rate {rep.max_obstacle_rate:.4f} (robot {i}, obstacle {o}, step {k + 1}); "
            f"largest 95 % upper bound {up_o.max():.4f}; epsilon {rep.epsilon}"
        )
    if rep.pair_rates.size:
        pp, k = np.unravel_index(int(np.argmax(rep.pair_rates)), rep.pair_rates.shape)
        print(
            f"  separations: worst rate {rep.max_pair_rate:.4f} (pair {pp}, step {k + 1}); "
            f"largest 95 % upper "
            f"bound {up_p.max():.4f}; delta {rep.delta}"
        )
    bad = rep.significant_violations(args.alpha)
    print(f"  constraints violated significantly (Clopper-Pearson, family-wise alpha {args.alpha}): {bad}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
