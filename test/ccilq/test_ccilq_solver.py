"""The CCILQ solver on small problems: LQR fixed point, chance constraints met, honest statuses."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest
from ccilq_testlib import BOX, make_problem

from formation_planner.ccilq import (
    CcilqStatus,
    _Game,
    gaussian_quantile,
    lqr_reference,
    polygon_distance,
    solve_ccilq,
)
from formation_planner.dynamics import euler_step, linearise, midpoint_step, rollout
from formation_planner.exceptions import ProblemDefinitionError
from formation_planner.settings import CcilqSettings


def test_unconstrained_single_robot_converges_to_the_lqr_of_its_own_linearisation() -> None:
    """One player, no constraints: at the solver's fixed point the feedback policy is the finite-horizon
    LQR of the linearised dynamics and quadratic costs (computed here independently), and the LQR's
    feed-forward vanishes (the nominal is stationary)."""
    x0 = np.array([[0.0, 0.0, 0.3]])
    goal = np.array([[0.15, 0.05]])
    pb = make_problem(x0, goal, N=25)
    s = CcilqSettings(
        damping=0.0,
        damping_min=0.0,
        step_tolerance=1e-6,
        cost_tolerance=1e-12,
        max_iterations=200,
        cold_time_limit=30.0,
    )
    res = solve_ccilq(pb, s)
    assert res.status is CcilqStatus.CONVERGED, res.message
    assert res.inputs[..., 0].max() < 0.25 and np.abs(res.inputs[..., 1]).max() < 1.5  # limits inactive
    N = pb.horizon
    A, B, _ = linearise(res.states[0, :N], res.inputs[0], pb.dt)
    w_goal, w_smooth, w_ref, _ = pb.weights
    Q = np.zeros((N + 1, 3, 3))
    q = np.zeros((N + 1, 3))
    Q[1:, :2, :2] = 2 * (w_goal + w_ref) * np.eye(2)
    q[1:, :2] = 2 * w_goal * (res.states[0, 1:, :2] - goal) + 2 * w_ref * (res.states[0, 1:, :2] - goal)
    R = np.repeat((2 * w_smooth * np.eye(2))[None], N, axis=0)
    r = 2 * w_smooth * res.inputs[0]
    K, g, _, _ = lqr_reference(A, B, Q, q, R, r)
    assert res.gains == pytest.approx(K, abs=2e-4 * np.abs(K).max())
    assert np.abs(g).max() < 1e-3  # stationary: no further improvement
    # the nominal is the exact Euler rollout of its inputs
    assert res.states == pytest.approx(rollout(x0, res.inputs, pb.dt), abs=1e-12)


def test_converged_solution_meets_the_tightened_chance_constraints() -> None:
    """A robot passing a box and a second robot crossing its path: at convergence every deterministic
    reformulation sd - c - z sqrt(n' Sigma n) >= 0 (and the same for the pair) holds, recomputed here
    from the returned covariances."""
    x0 = np.array([[0.0, 0.4, 0.0], [1.2, -0.6, 1.5708]])
    goals = np.array([[1.8, 0.05], [1.2, 0.9]])
    # straight-line nominals: robot 0 is pulled into the box's clearance, the two meet at (1.2, 0.4)
    pb = make_problem(x0, goals, N=40, obstacles=(BOX,), initial_inputs=np.tile([0.25, 0.0], (2, 40, 1)))
    res = solve_ccilq(pb, CcilqSettings(cold_time_limit=30.0, covariance_model="game"))
    assert res.status is CcilqStatus.CONVERGED, res.message
    assert res.max_residual <= 1e-3
    z = gaussian_quantile(pb.epsilon)
    P = res.states[:, 1:, :2]
    for i in range(2):
        sd, n = polygon_distance(P[i], BOX)
        cov = res.covariances[1:, 3 * i : 3 * i + 2, 3 * i : 3 * i + 2]
        sigma = np.sqrt(np.einsum("ki,kij,kj->k", n, cov, n))
        assert np.all(sd - 0.1 - z * sigma >= -1e-3)
    rel = P[0] - P[1]
    dist = np.linalg.norm(rel, axis=1)
    eta = rel / dist[:, None]
    C = res.covariances[1:]
    Srr = C[:, 0:2, 0:2] + C[:, 3:5, 3:5] - C[:, 0:2, 3:5] - C[:, 3:5, 0:2]
    sigma_p = np.sqrt(np.einsum("ki,kij,kj->k", eta, Srr, eta))
    assert np.all(dist - 0.2 - gaussian_quantile(pb.delta) * sigma_p >= -1e-3)
    assert dist.min() < 0.3, "the test needs the separation to matter"
    # the returned covariances are those of the returned policy in closed loop
    A, B, _ = linearise(res.states[:, :-1].transpose(1, 0, 2), res.inputs.transpose(1, 0, 2), pb.dt)
    Sig = np.zeros((6, 6))
    for k in range(pb.horizon):
        Ak = np.zeros((6, 6))
        Bk = np.zeros((6, 4))
        for i in range(2):
            Ak[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] = A[k, i]
            Bk[3 * i : 3 * i + 3, 2 * i : 2 * i + 2] = B[k, i]
        Fk = Ak - Bk @ res.gains[k]
        W = np.kron(np.eye(2), pb.noise[0])
        Sig = Fk @ Sig @ Fk.T + W
        assert res.covariances[k + 1] == pytest.approx(Sig, rel=1e-9, abs=1e-15)


def test_statuses_are_honest_and_the_plan_stays_dynamically_consistent() -> None:
    x0 = np.array([[0.0, 0.05, 0.0]])
    goal = np.array([[1.6, 0.05]])
    pb = make_problem(x0, goal, N=40, obstacles=(BOX,), initial_inputs=np.tile([0.5, 3.0], (1, 40, 1)))
    past = solve_ccilq(pb, CcilqSettings(), deadline=time.perf_counter() - 1.0)
    assert past.status is CcilqStatus.TIME_LIMIT and not past.success
    assert past.iterations == 0 and past.converge_s is None
    # even without an iteration the inputs are clipped to the limits and the states their rollout
    assert past.inputs[..., 0].max() <= 0.3 and np.abs(past.inputs[..., 1]).max() <= 2.0
    assert past.states == pytest.approx(rollout(x0, past.inputs, pb.dt), abs=1e-12)
    one = solve_ccilq(pb, CcilqSettings(max_iterations=1, warm_iterations=1))
    assert one.status is CcilqStatus.ITERATION_LIMIT and one.iterations == 1
    assert one.states == pytest.approx(rollout(x0, one.inputs, pb.dt), abs=1e-12)
    full = solve_ccilq(pb, CcilqSettings(cold_time_limit=30.0))
    assert full.status is CcilqStatus.CONVERGED and full.converge_s is not None
    assert full.converge_s <= full.solve_s
    # the policy u = -K x + g reproduces the nominal inputs on the nominal states
    for k in (0, 10, 39):
        assert full.policy(k, full.states[:, k]) == pytest.approx(full.inputs[:, k], abs=1e-9)


@pytest.mark.parametrize("midpoint", [False, True])
def test_game_jacobians_match_finite_differences_of_its_rollout(midpoint: bool) -> None:
    """The game's A, B are the derivatives of the step it rolls out (Euler, or heading at mid-step,
    where the position also depends on omega)."""
    x0 = np.array([[0.0, 0.0, 0.3], [0.5, 0.4, -1.0]])
    goals = np.array([[1.5, 0.2], [-0.5, 0.4]])
    N = 3
    u = np.array([[[0.25, 1.5], [0.1, -2.0], [0.3, 0.5]], [[0.2, -1.0], [0.05, 1.8], [0.15, 0.0]]])
    pb = make_problem(x0, goals, N=N, midpoint=midpoint, initial_inputs=u)
    g = _Game(pb, CcilqSettings())
    xbar = rollout(x0, u, pb.dt, midpoint=midpoint)
    A, B = g.linearise(xbar, u)
    step = midpoint_step if midpoint else euler_step
    h = 1e-6
    for k in range(N):
        xk, uk = xbar[:, k].reshape(-1), u[:, k].reshape(-1)
        f0 = step(xk.reshape(2, 3), uk.reshape(2, 2), pb.dt).reshape(-1)
        for c in range(6):
            e = np.zeros(6)
            e[c] = h
            fd = (step((xk + e).reshape(2, 3), uk.reshape(2, 2), pb.dt).reshape(-1) - f0) / h
            assert A[k][:, c] == pytest.approx(fd, abs=1e-5)
        for c in range(4):
            e = np.zeros(4)
            e[c] = h
            fd = (step(xk.reshape(2, 3), (uk + e).reshape(2, 2), pb.dt).reshape(-1) - f0) / h
            assert B[k][:, c] == pytest.approx(fd, abs=1e-5)
    if midpoint:
        assert np.abs(B[:, 0, 1]).max() > 1e-4  # omega moves the position within the step
    else:
        assert np.all(B[:, 0, 1] == 0.0)


def test_midpoint_game_converges_to_its_own_exact_rollout() -> None:
    x0 = np.array([[0.0, 0.0, 0.8]])
    u0 = np.tile([0.2, 0.0], (1, 40, 1))
    pb = make_problem(x0, np.array([[1.0, -0.3]]), N=40, midpoint=True, initial_inputs=u0)
    res = solve_ccilq(pb, CcilqSettings(cold_time_limit=30.0))
    assert res.status is CcilqStatus.CONVERGED
    assert res.states == pytest.approx(rollout(x0, res.inputs, pb.dt, midpoint=True), abs=1e-12)
    assert not np.allclose(res.states, rollout(x0, res.inputs, pb.dt), atol=1e-4)  # it turned


def _cost(pb, res) -> float:  # type: ignore[no-untyped-def]
    """The seed's C1 + C2 + C3 of a single-robot solution (targets fixed), recomputed here."""
    w_goal, w_smooth, w_ref, _ = pb.weights
    P = res.states[:, 1:, :2]
    return float(
        w_goal * np.sum((P - pb.goal_targets) ** 2)
        + w_ref * np.sum((P - pb.reference) ** 2)
        + w_smooth * np.sum(res.inputs**2)
    )


@pytest.mark.parametrize("model", ["driver", "game"])
def test_warm_start_from_the_solution_is_nearly_stationary(model: str) -> None:
    """Restarted from its own solution (warm start, same problem), the solver converges again at once
    in cost: the objective moves by less than 2 % (the inner loop stops on its step and merit
    tolerances: a restart still gains about 1 %), in no more iterations than the cold solve."""
    x0 = np.array([[0.0, 0.05, 0.0]])
    pb = make_problem(x0, np.array([[1.6, 0.05]]), N=40, obstacles=(BOX,))
    s = CcilqSettings(cold_time_limit=30.0, time_limit=30.0, covariance_model=model)
    cold = solve_ccilq(pb, s)
    assert cold.success
    again = solve_ccilq(dataclasses.replace(pb, initial_inputs=cold.inputs), s, warm_start=cold.warm_start())
    assert again.success
    assert again.iterations <= cold.iterations
    assert abs(_cost(pb, again) - _cost(pb, cold)) <= 0.02 * _cost(pb, cold)


def test_problem_definition_errors_name_the_array() -> None:
    x0 = np.array([[0.0, 0.0, 0.0]])
    pb = make_problem(x0, np.array([[1.0, 0.0]]), N=10)
    with pytest.raises(ProblemDefinitionError, match="goal_targets"):
        solve_ccilq(dataclasses.replace(pb, goal_targets=np.zeros((1, 9, 2))))
    with pytest.raises(ProblemDefinitionError, match="noise"):
        solve_ccilq(dataclasses.replace(pb, noise=np.zeros((2, 3, 3))))
    with pytest.raises(ProblemDefinitionError, match="NaN"):
        solve_ccilq(dataclasses.replace(pb, reference=np.full((1, 10, 2), np.nan)))
    with pytest.raises(ProblemDefinitionError, match="epsilon"):
        solve_ccilq(dataclasses.replace(pb, epsilon=0.7))
