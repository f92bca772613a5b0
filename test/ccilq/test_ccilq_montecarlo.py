"""Monte Carlo validation of the game's own model: noisy closed-loop rollouts of a solved game under its
feedback policy, with the chance constraints' covariances of that policy (``covariance_model: game``).
(No robot runs that policy: test_ccilq_driver_montecarlo.py checks the plans as the drivers track them.)"""

from __future__ import annotations

import dataclasses

import numpy as np
from ccilq_testlib import BOX, make_problem

from formation_planner.ccilq import CcilqProblem, CcilqStatus, monte_carlo, solve_ccilq
from formation_planner.settings import CcilqSettings

N_ROLLOUTS = 3000
ALPHA = 1e-3  # family-wise error of the check (Bonferroni over every chance constraint)
GAME = CcilqSettings(cold_time_limit=30.0, covariance_model="game")


def _problem() -> CcilqProblem:
    """Active constraints: robot 0's goal lies inside the box's clearance (it parks against the face),
    robots 1 and 2 have goals 0.1 m apart (d = 0.2 m: they stop facing each other)."""
    x0 = np.array([[0.0, 0.0, 0.0], [0.5, 0.45, 1.5708], [0.5, 1.25, -1.5708]])
    goals = np.array([[0.55, 0.0], [0.5, 0.8], [0.5, 0.9]])
    return make_problem(x0, goals, N=40, obstacles=(BOX,))


def test_violation_rates_are_within_epsilon_and_delta() -> None:
    """3000 rollouts (fixed seed) of the nonlinear unicycle with w ~ N(0, W) under u = -K x + g. The
    check is statistical, not on the raw rates: a constraint fails only when the one-sided
    Clopper–Pearson lower bound of its violation rate, at confidence 1 - 1e-3 / (number of
    constraints), exceeds its epsilon or delta, which a correct solver does with probability below
    1e-3 whatever the seed."""
    pb = _problem()
    res = solve_ccilq(pb, GAME)
    assert res.status is CcilqStatus.CONVERGED, res.message
    rep = monte_carlo(pb, res, N_ROLLOUTS, np.random.default_rng(12345))
    assert rep.significant_violations(ALPHA) == 0
    # both kinds of constraint are active (the rollouts do cross them): the check has something to check
    assert rep.max_obstacle_rate > 0.0 and rep.max_pair_rate > 0.0
    # on this seed even the one-sided 95 % upper bounds stay below the allowed rates
    assert rep.obstacle_bounds[1].max() <= pb.epsilon
    assert rep.pair_bounds[1].max() <= pb.delta


def test_without_the_back_off_the_same_check_fails() -> None:
    """Negative control: solved with epsilon = delta = 0.49 (back-off ~0, but for the solver's 1 mm
    residual tolerance) the nominal sits about on the constraint boundaries and a fifth to a half of the
    rollouts violate them; judged against 0.05 the check flags them."""
    loose = dataclasses.replace(_problem(), epsilon=0.49, delta=0.49)
    res = solve_ccilq(loose, GAME)
    assert res.status is CcilqStatus.CONVERGED, res.message
    rep = monte_carlo(loose, res, 1000, np.random.default_rng(54321))
    assert rep.significant_violations(ALPHA, epsilon=0.05, delta=0.05) > 0
    assert rep.max_obstacle_rate > 0.15 and rep.max_pair_rate > 0.15  # (the 1 mm residual tolerance stays)
