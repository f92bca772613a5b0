"""The chance guarantee describes the robots that run: a solved CCILQ plan tracked by the driver's law
(the simulator's robot model, the plan's noise) keeps every chance constraint's violation rate within
epsilon / delta, and a deliberately shrunk tightening does not (the negative control)."""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path

import numpy as np
import pytest
from ccilq_testlib import BOX, make_problem

from formation_planner.ccilq import (
    CcilqProblem,
    CcilqStatus,
    gaussian_quantile,
    polygon_distance,
    solve_ccilq,
)
from formation_planner.settings import CcilqSettings, SimSettings
from formation_planner.sim import add_process_noise
from formation_planner.tracking_covariance import tracking_moments
from formation_planner.tracking_montecarlo import driver_monte_carlo
from jetbot_driver.controller import VelocityLimits

ALPHA = 1e-3  # family-wise error of the check (Bonferroni over every chance constraint)
SETTINGS = CcilqSettings(cold_time_limit=30.0)
GAINS = SETTINGS.tracking
PERIOD = 1.0 / SETTINGS.driver_rate_hz
ROOT = Path(__file__).resolve().parents[2]


def _problem() -> CcilqProblem:
    """Two robots, both kinds of constraint active: robot 0's goal lies inside the box's clearance (it
    drives up to the face and parks against it), robot 1's goal is 0.11 m from where robot 0 parks
    (d = 0.2 m: it stops as close as the separation lets it)."""
    x0 = np.array([[0.0, 0.0, 0.0], [0.3, 0.6, -np.pi / 2]])
    goals = np.array([[0.55, 0.0], [0.45, 0.1]])
    return make_problem(x0, goals, N=40, obstacles=(BOX,), weights=(2.0, 0.45, 0.1, 0.1))


@pytest.fixture(scope="module")
def solved() -> tuple[CcilqProblem, object]:
    pb = _problem()
    res = solve_ccilq(pb, SETTINGS)
    assert res.status is CcilqStatus.CONVERGED, res.message
    return pb, res


def test_rates_under_the_driver_law_are_within_epsilon_and_delta(solved) -> None:  # type: ignore[no-untyped-def]
    """800 rollouts (fixed seed) of tracking_command at 20 Hz on exact arcs, 10 ms steps, the plan's
    W per step at rest too, no safety filter, no replanning. A constraint fails only when the
    one-sided Clopper–Pearson lower bound of its violation rate, at confidence 1 - 1e-3 / (number of
    constraints), exceeds epsilon or delta, which a correct model does with probability below 1e-3
    whatever the seed."""
    pb, res = solved
    rep = driver_monte_carlo(pb, res, 800, np.random.default_rng(2024), GAINS, PERIOD)
    assert rep.significant_violations(ALPHA) == 0
    # both kinds of constraint are active (rollouts do cross them): the check has something to check
    assert rep.max_obstacle_rate > 0.0 and rep.max_pair_rate > 0.0


def test_a_shrunk_tightening_violates_them(solved) -> None:  # type: ignore[no-untyped-def]
    """Negative control: the same problem solved with every back-off times 0.2 sits closer to the
    constraints than the driver's errors allow; the same check, on fewer rollouts, flags it."""
    pb, res = solved
    weak = solve_ccilq(dataclasses.replace(pb, backoff_scale=0.2), SETTINGS)
    assert weak.status is CcilqStatus.CONVERGED, weak.message
    rep = driver_monte_carlo(pb, weak, 300, np.random.default_rng(4202), GAINS, PERIOD)
    assert rep.significant_violations(ALPHA) > 0
    assert rep.max_obstacle_rate > 0.15 and rep.max_pair_rate > 0.15
    # ... while the plan with the full tightening, on the same rollouts' seed, is not flagged
    ok = driver_monte_carlo(pb, res, 300, np.random.default_rng(4202), GAINS, PERIOD)
    assert ok.significant_violations(ALPHA) == 0


def test_noise_five_times_the_plans_model_violates_them(solved) -> None:  # type: ignore[no-untyped-def]
    """The other negative control: the plan's tightening unchanged, the robots five times noisier."""
    pb, res = solved
    rep = driver_monte_carlo(pb, res, 300, np.random.default_rng(99), GAINS, PERIOD, noise_scale=5.0)
    assert rep.significant_violations(ALPHA) > 0


def test_the_driver_model_is_the_default_and_describes_independent_robots(solved) -> None:  # type: ignore[no-untyped-def]
    """Each driver tracks its own plan: the joint covariance is block-diagonal and there is an
    expected tracking error; the game's feedback couples the robots and has none."""
    pb, res = solved
    assert CcilqSettings().covariance_model == "driver"
    C = res.covariances
    assert np.all(C[:, :3, 3:] == 0.0) and np.all(C[:, 3:, :3] == 0.0)
    assert res.tracking_mean is not None and np.max(np.abs(res.tracking_mean[..., :2])) > 1e-4
    game = solve_ccilq(pb, dataclasses.replace(SETTINGS, covariance_model="game"))
    assert game.tracking_mean is None
    assert np.max(np.abs(game.covariances[:, :3, 3:])) > 0.0


def test_converged_driver_solution_meets_its_chance_constraints_exactly() -> None:
    """At convergence every tightened constraint holds with the moments recomputed here, independently
    of the solver, from the returned plan: ``sd - c >= z sqrt(n' Sigma n) + max(0, -n' mu)`` per robot
    and obstacle, the same for the pair with the difference of two independent robots' errors (the
    solver's residual tolerance is part of its tightening, so "converged" means no shortfall at all)."""
    x0 = np.array([[0.0, 0.4, 0.0], [1.2, -0.6, 1.5708]])
    goals = np.array([[1.8, 0.05], [1.2, 0.9]])
    pb = make_problem(x0, goals, N=40, obstacles=(BOX,), initial_inputs=np.tile([0.25, 0.0], (2, 40, 1)))
    res = solve_ccilq(pb, SETTINGS)
    assert res.status is CcilqStatus.CONVERGED, res.message
    mom = tracking_moments(
        res.states,
        res.inputs,
        pb.dt,
        pb.noise,
        GAINS,
        VelocityLimits(pb.v_max, pb.omega_max, pb.v_min),
        PERIOD,
    )
    for i in range(2):
        assert res.covariances[:, 3 * i : 3 * i + 3, 3 * i : 3 * i + 3] == pytest.approx(
            mom.cov[i], abs=1e-15
        )
    z = gaussian_quantile(pb.epsilon)
    P = res.states[:, 1:, :2]
    mu = mom.mean[:, 1:, :2]
    tight = []
    for i in range(2):
        sd, n = polygon_distance(P[i], BOX)
        sigma = np.sqrt(np.einsum("ki,kij,kj->k", n, mom.cov[i, 1:, :2, :2], n))
        slack = sd - 0.1 - z * sigma - np.maximum(-np.sum(n * mu[i], axis=1), 0.0)
        assert np.all(slack >= -1e-9)
        tight.append(slack.min())
    rel = P[0] - P[1]
    dist = np.linalg.norm(rel, axis=1)
    eta = rel / dist[:, None]
    Srr = mom.cov[0, 1:, :2, :2] + mom.cov[1, 1:, :2, :2]
    sigma_p = np.sqrt(np.einsum("ki,kij,kj->k", eta, Srr, eta))
    slack_p = (
        dist
        - 0.2
        - gaussian_quantile(pb.delta) * sigma_p
        - np.maximum(-np.sum(eta * (mu[0] - mu[1]), axis=1), 0.0)
    )
    assert np.all(slack_p >= -1e-9)
    assert min(tight) < 5e-3 and slack_p.min() < 5e-3, "the test needs the constraints to be active"


def test_process_noise_of_the_simulator() -> None:
    """Heading noise per step has the set standard deviation; robots at rest get none unless asked;
    without heading noise nothing is drawn for it (earlier runs keep their random streams)."""
    s = SimSettings(step=0.01, process_noise=0.003, process_noise_heading=0.006)
    M = 40000
    state = np.zeros((M, 3))
    v = np.where(np.arange(M) < M // 2, 0.2, 0.0)
    add_process_noise(state, v, s, np.random.default_rng(1))
    moving, resting = state[: M // 2], state[M // 2 :]
    assert np.all(resting == 0.0)
    assert abs(moving[:, 2].std() / (0.006 * 0.1) - 1.0) < 0.03
    assert abs(moving[:, :2].std() / (0.003 * 0.1) - 1.0) < 0.03
    at_rest = dataclasses.replace(s, process_noise_at_rest=True)
    state = np.zeros((M, 3))
    add_process_noise(state, v, at_rest, np.random.default_rng(1))
    assert abs(state[M // 2 :, 2].std() / (0.006 * 0.1) - 1.0) < 0.03
    a, b = np.random.default_rng(5), np.random.default_rng(5)
    x1, x2 = np.zeros((3, 3)), np.zeros((3, 3))
    add_process_noise(x1, np.ones(3), dataclasses.replace(s, process_noise_heading=0.0), a)
    x2[:, :2] += b.normal(0.0, 0.003 * 0.1, (3, 2))
    assert np.array_equal(x1, x2) and a.random() == b.random()


def _script():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location(
        "montecarlo_ccilq", ROOT / "scripts" / "montecarlo_ccilq.py"
    )
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_script_passes_the_plan_and_flags_the_negative_control(capsys) -> None:  # type: ignore[no-untyped-def]
    mc = _script()
    scen = str(ROOT / "config" / "scenarios" / "seed_3.yaml")
    assert mc.main(["--scenario", scen, "--rollouts", "150", "--seed", "1"]) == 0
    out = capsys.readouterr().out
    assert "driver law at 20 Hz" in out and "constraints violated significantly" in out and ": 0" in out
    assert mc.main(["--scenario", scen, "--rollouts", "150", "--shrink", "0.1"]) == 1
    assert mc.main(["--scenario", str(ROOT / "no_such.yaml")]) == 2
    with pytest.raises(SystemExit) as ex:
        mc.main(["--rollouts", "0"])
    assert ex.value.code == 2
