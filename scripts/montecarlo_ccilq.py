#!/usr/bin/env python3
"""Monte Carlo check of the CCILQ chance constraints with the robots as they run.

    python scripts/montecarlo_ccilq.py [--scenario config/scenarios/seed_3.yaml] [--rollouts 4000]
        [--seed 0] [--alpha 0.001] [--model driver|game] [--law driver|game] [--shrink F]
        [--noise-scale S] [--rate-hz 20]

Solves the planner's first (cold) problem of the scenario, with the chance constraints' moments from
``--model`` (``driver``: the drivers' tracking law, the default; ``game``: the game's own feedback),
then rolls the plan out ``--rollouts`` times, open loop in the planner (no replanning: the chance
constraints are a promise of one plan), with ``--law``:

- ``driver`` (default): the simulator's robot model with the real driver law
  (:func:`formation_planner.tracking_montecarlo.driver_monte_carlo`): ``tracking_command`` every
  ``1 / --rate-hz`` s on the true pose, exact unicycle arcs in 10 ms steps, the planner's process
  noise ``W`` per plan step (position and heading, at rest too) entering at every step; the safety
  filter off (it is a separate layer: it would hide what the plan's tightening does);
- ``game``: the game's feedback policy ``u = -K x + g`` on Euler steps (the game's own model, which no
  robot runs: :func:`formation_planner.ccilq.monte_carlo`).

For every chance constraint (each robot, obstacle and step: ``sd(p) >= c``; each pair and step:
``||p_i - p_j|| >= d``, the clearances the constraints asked for) it counts the violations and prints
the worst rates with one-sided 95 % Clopper–Pearson upper bounds, and the number of constraints
whose rate exceeds epsilon/delta significantly (Clopper–Pearson lower bound at ``1 - alpha / m``
above the allowed rate, Bonferroni over the m constraints). ``--shrink F`` solves with every chance
back-off times F (``F < 1``: a deliberately weak tightening, the negative control, which should be
flagged); ``--noise-scale S`` multiplies the rollouts' noise (not the plan's).

Exit status: 0 when no constraint is violated significantly, 1 when some is, 2 on bad input.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

from formation_planner.ccilq import CcilqResult, MonteCarloReport, monte_carlo, solve_ccilq
from formation_planner.ccilq_planner import CcilqPlanner
from formation_planner.exceptions import FormationError
from formation_planner.scenario import load_scenario
from formation_planner.tracking_montecarlo import driver_monte_carlo

ROOT = Path(__file__).resolve().parents[1]


def _positive(kind: type[float] | type[int]):  # type: ignore[no-untyped-def]
    def conv(text: str) -> float | int:
        v = kind(text)
        if not v > 0:
            raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
        return v

    return conv


def report_lines(rep: MonteCarloReport) -> list[str]:
    """The worst rates and their one-sided 95 % Clopper–Pearson upper bounds."""
    out = [f"{rep.n_rollouts} rollouts, {rep.n_constraints} chance constraints"]
    up_o, up_p = rep.obstacle_bounds[1], rep.pair_bounds[1]
    if rep.obstacle_rates.size:
        i, o, k = np.unravel_index(int(np.argmax(rep.obstacle_rates)), rep.obstacle_rates.shape)
        out.append(
            f"  obstacles: worst rate {rep.max_obstacle_rate:.4f} (robot {i}, obstacle {o}, step {k + 1}), "
            f"its 95 % upper bound {up_o[i, o, k]:.4f}; largest 95 % upper bound {up_o.max():.4f}; "
            f"epsilon {rep.epsilon}"
        )
    if rep.pair_rates.size:
        pp, k = np.unravel_index(int(np.argmax(rep.pair_rates)), rep.pair_rates.shape)
        out.append(
            f"  separations: worst rate {rep.max_pair_rate:.4f} (pair {pp}, step {k + 1}), its 95 % upper "
            f"bound {up_p[pp, k]:.4f}; largest 95 % upper bound {up_p.max():.4f}; delta {rep.delta}"
        )
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default=str(ROOT / "config" / "scenarios" / "seed_3.yaml"))
    p.add_argument("--rollouts", type=_positive(int), default=4000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--alpha", type=_positive(float), default=1e-3, help="family-wise error of the check")
    p.add_argument(
        "--model", choices=("driver", "game"), help="covariance model of the plan (default: the scenario's)"
    )
    p.add_argument("--law", choices=("driver", "game"), default="driver", help="what executes the plan")
    p.add_argument("--shrink", type=_positive(float), default=1.0, help="factor on every chance back-off")
    p.add_argument("--noise-scale", type=_positive(float), default=1.0, help="factor on the rollouts' noise")
    p.add_argument("--rate-hz", type=_positive(float), help="driver control rate (default: the settings')")
    args = p.parse_args(argv)
    if args.alpha >= 1:
        p.error(f"--alpha must lie in (0, 1), got {args.alpha}")
    try:
        scen = load_scenario(args.scenario)
    except FormationError as ex:
        print(f"montecarlo_ccilq: {ex}", file=sys.stderr)
        return 2
    planner = CcilqPlanner(scen)
    s = dataclasses.replace(planner.settings, cold_time_limit=30.0)
    if args.model is not None:
        s = dataclasses.replace(s, covariance_model=args.model)
    if args.rate_hz is not None:
        s = dataclasses.replace(s, driver_rate_hz=args.rate_hz)
    planner.settings = s
    planner.plan(0.0, scen.starts)
    pb, res = planner.last_problem, planner.last_result
    if pb is None or res is None:
        print("montecarlo_ccilq: the planner made no CCILQ solve of the first problem", file=sys.stderr)
        return 2
    if args.shrink != 1.0:
        res = solve_ccilq(dataclasses.replace(pb, backoff_scale=args.shrink), s)
    print(
        f"scenario {scen.name}: {len(scen.robots)} robots, {len(scen.obstacles)} obstacles, horizon "
        f"{pb.horizon} x {pb.dt} s; covariance model {s.covariance_model}, back-off x {args.shrink:g}; "
        f"solve {res.status.value} in {res.iterations} iterations, residual {res.max_residual:.1e} m"
    )
    print(
        f"noise W per robot and plan step: position std {s.noise_position} m, heading std "
        f"{s.noise_heading} rad (rollouts x {args.noise_scale:g}); epsilon {pb.epsilon}, delta {pb.delta}"
    )
    t0 = time.perf_counter()
    rep = _rollouts(args, pb, res, s)
    law = f"driver law at {s.driver_rate_hz:g} Hz" if args.law == "driver" else "game policy"
    print(f"executed by the {law} ({time.perf_counter() - t0:.1f} s)")
    for line in report_lines(rep):
        print(line)
    bad = rep.significant_violations(args.alpha)
    print(f"  constraints violated significantly (Clopper-Pearson, family-wise alpha {args.alpha}): {bad}")
    return 1 if bad else 0


def _rollouts(args: argparse.Namespace, pb, res: CcilqResult, s) -> MonteCarloReport:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(args.seed)
    if args.law == "driver":
        return driver_monte_carlo(
            pb, res, args.rollouts, rng, s.tracking, 1.0 / s.driver_rate_hz, noise_scale=args.noise_scale
        )
    noisy = dataclasses.replace(pb, noise=pb.noise * args.noise_scale**2)
    return monte_carlo(noisy, res, args.rollouts, rng)


if __name__ == "__main__":
    sys.exit(main())
