"""Known answers of the LQ game solver: one player is LQR; two players are a Nash equilibrium."""

from __future__ import annotations

import numpy as np
import pytest

from formation_planner.ccilq import lqr_reference, solve_lq_game
from formation_planner.exceptions import ProblemDefinitionError


def _random_lq(rng: np.random.Generator, N: int, n: int, m: int) -> tuple[np.ndarray, ...]:
    A = np.eye(n) + 0.2 * rng.normal(size=(N, n, n))
    B = 0.3 * rng.normal(size=(N, n, m))
    Q = np.empty((N + 1, n, n))
    for k in range(N + 1):
        M = rng.normal(size=(n, n))
        Q[k] = 0.2 * M @ M.T
    q = rng.normal(size=(N + 1, n))
    R = np.empty((N, m, m))
    for k in range(N):
        M = rng.normal(size=(m, m))
        R[k] = M @ M.T + 0.5 * np.eye(m)
    r = rng.normal(size=(N, m))
    return A, B, Q, q, R, r


def _riccati_textbook(A, B, Q, q, R, r):  # type: ignore[no-untyped-def]
    """Independent finite-horizon LQR: dynamic programming on V_k(x) = x'Px/2 + p'x, written from the
    Bellman equation directly (a different form of the recursion than the solver's)."""
    N, n, _ = A.shape
    P, p = Q[N].copy(), q[N].copy()
    K = np.zeros((N, B.shape[2], n))
    g = np.zeros((N, B.shape[2]))
    for k in range(N - 1, -1, -1):
        H = np.block(
            [[Q[k] + A[k].T @ P @ A[k], A[k].T @ P @ B[k]], [B[k].T @ P @ A[k], R[k] + B[k].T @ P @ B[k]]]
        )
        h = np.concatenate([q[k] + A[k].T @ p, r[k] + B[k].T @ p])
        Huu, Hux, hu = H[n:, n:], H[n:, :n], h[n:]
        K[k] = np.linalg.inv(Huu) @ Hux
        g[k] = -np.linalg.inv(Huu) @ hu
        P = H[:n, :n] - Hux.T @ np.linalg.inv(Huu) @ Hux
        p = h[:n] - Hux.T @ np.linalg.inv(Huu) @ hu
    return K, g


def test_one_player_game_is_finite_horizon_lqr() -> None:
    rng = np.random.default_rng(3)
    A, B, Q, q, R, r = _random_lq(rng, N=12, n=4, m=2)
    sol = solve_lq_game(A, B, Q[None], q[None], R[None], r[None], [2])
    K_ref, g_ref = _riccati_textbook(A, B, Q, q, R, r)
    assert pytest.approx(K_ref, abs=1e-9, rel=1e-9) == sol.K
    assert sol.g == pytest.approx(g_ref, abs=1e-9, rel=1e-9)
    K2, g2, P2, _ = lqr_reference(A, B, Q, q, R, r)
    assert pytest.approx(K2, abs=1e-9) == sol.K
    assert sol.g == pytest.approx(g2, abs=1e-9)
    assert sol.Z[0] == pytest.approx(P2, abs=1e-8)


def test_one_player_lqr_policy_is_optimal_against_perturbations() -> None:
    """The policy's open-loop trajectory from x0 minimises the cost: perturbing any input raises it."""
    rng = np.random.default_rng(5)
    A, B, Q, q, R, r = _random_lq(rng, N=8, n=3, m=2)
    sol = solve_lq_game(A, B, Q[None], q[None], R[None], r[None], [2])
    x0 = rng.normal(size=3)

    def cost(us: np.ndarray) -> float:
        x, J = x0.copy(), 0.0
        for k in range(8):
            J += 0.5 * x @ Q[k] @ x + q[k] @ x + 0.5 * us[k] @ R[k] @ us[k] + r[k] @ us[k]
            x = A[k] @ x + B[k] @ us[k]
        return J + 0.5 * x @ Q[8] @ x + q[8] @ x

    x, us = x0.copy(), np.zeros((8, 2))
    for k in range(8):
        us[k] = -sol.K[k] @ x + sol.g[k]
        x = A[k] @ x + B[k] @ us[k]
    best = cost(us)
    for _ in range(20):
        assert cost(us + 1e-3 * rng.normal(size=us.shape)) > best


def test_single_stage_two_player_game_solves_the_stacked_first_order_conditions() -> None:
    """N = 1: feedback and open-loop Nash coincide. Reference: the linear system of both players'
    stationarity conditions d J_i / d u_i = 0, assembled from the costs directly."""
    rng = np.random.default_rng(7)
    n, m1, m2 = 3, 1, 2
    m = m1 + m2
    A = np.eye(n) + 0.3 * rng.normal(size=(1, n, n))
    B = rng.normal(size=(1, n, m))
    Q = np.zeros((2, 2, n, n))
    q = np.zeros((2, 2, n))
    R = np.zeros((2, 1, m, m))
    r = np.zeros((2, 1, m))
    for i in range(2):
        M = rng.normal(size=(n, n))
        Q[i, 1] = M @ M.T
        q[i, 1] = rng.normal(size=n)
        Mr = rng.normal(size=(m, m))
        R[i, 0] = Mr @ Mr.T + np.eye(m)  # each player also pays for the other's input
        r[i, 0] = rng.normal(size=m)
    x0 = rng.normal(size=n)
    sol = solve_lq_game(A, B, Q, q, R, r, [m1, m2])
    u_game = -sol.K[0] @ x0 + sol.g[0]
    # J_i(u) = 1/2 (A x0 + B u)' Q_i (A x0 + B u) + q_i' (A x0 + B u) + 1/2 u' R_i u + r_i' u
    rows, rhs = [], []
    for i, sl in enumerate((slice(0, m1), slice(m1, m))):
        H = B[0].T @ Q[i, 1] @ B[0] + R[i, 0]  # Hessian of J_i in the stacked u
        gr = B[0].T @ (Q[i, 1] @ A[0] @ x0 + q[i, 1]) + r[i, 0]
        rows.append(H[sl])
        rhs.append(-gr[sl])
    u_ref = np.linalg.solve(np.vstack(rows), np.concatenate(rhs))
    assert u_game == pytest.approx(u_ref, abs=1e-10)


def _best_response_lqr(A, B, Q, q, R, r, K_other, g_other, sl_i, sl_o):  # type: ignore[no-untyped-def]
    """Player i's optimal feedback when the other plays u_o = -K_o x + g_o: an LQR on the closed-loop
    dynamics, with the other's input substituted into player i's cost (independent Riccati)."""
    N, n, _ = A.shape
    Ai = A - np.einsum("knm,kmj->knj", B[:, :, sl_o], K_other)
    ci = np.einsum("knm,km->kn", B[:, :, sl_o], g_other)
    Bi = B[:, :, sl_i]
    # augmented state z = (x, 1) absorbs the affine terms
    Az = np.zeros((N, n + 1, n + 1))
    Az[:, :n, :n] = Ai
    Az[:, :n, n] = ci
    Az[:, n, n] = 1.0
    Bz = np.zeros((N, n + 1, Bi.shape[2]))
    Bz[:, :n] = Bi
    Qz = np.zeros((N + 1, n + 1, n + 1))
    qz = np.zeros((N + 1, n + 1))
    Rz = R[:, sl_i, sl_i]
    rz = np.zeros((N, Bi.shape[2]))
    for k in range(N + 1):
        Qz[k, :n, :n] = Q[k]
        qz[k, :n] = q[k]
    for k in range(N):
        # cost of the other's input u_o = -K_o x + g_o in player i's cost, and the cross term
        Roo, Rio = R[k][sl_o, sl_o], R[k][sl_i, sl_o]
        Ko, go = K_other[k], g_other[k]
        Qz[k, :n, :n] += Ko.T @ Roo @ Ko
        Qz[k, :n, n] += -Ko.T @ Roo @ go
        Qz[k, n, :n] += -Ko.T @ Roo @ go
        Qz[k, n, n] += go @ Roo @ go
        qz[k, :n] += -Ko.T @ r[k][sl_o]
        qz[k, n] += r[k][sl_o] @ go
        rz[k] = r[k][sl_i]
        # cross term u_i' R_io u_o = u_i' R_io (-K_o x + g_o): a linear term in u_i depending on z
        # (handled by the augmented-state Riccati through an exact substitution below)
        assert np.allclose(Rio, 0.0), "this helper supports players that do not pay for each other's inputs"
    Kz, gz, _, _ = lqr_reference(Az, Bz, Qz, qz, Rz, rz)
    # u_i = -Kz z + gz = -Kz[:, :n] x - Kz[:, n] + gz
    return Kz[:, :, :n], gz - Kz[:, :, n]


def test_two_player_feedback_nash_is_a_mutual_best_response() -> None:
    """Feedback Nash (the equilibrium concept of the coupled Riccati recursion): with the other player
    on its policy, each player's policy is exactly its own LQR optimum (unilateral deviations do not
    pay), checked with an independent Riccati solve of each player's problem."""
    rng = np.random.default_rng(11)
    N, n, m1, m2 = 6, 4, 2, 1
    m = m1 + m2
    A = np.eye(n) + 0.15 * rng.normal(size=(N, n, n))
    B = 0.4 * rng.normal(size=(N, n, m))
    Q = np.zeros((2, N + 1, n, n))
    q = rng.normal(size=(2, N + 1, n))
    R = np.zeros((2, N, m, m))
    r = np.zeros((2, N, m))
    sls = (slice(0, m1), slice(m1, m))
    for i in range(2):
        for k in range(N + 1):
            M = rng.normal(size=(n, n))
            Q[i, k] = 0.3 * M @ M.T
        for k in range(N):
            Mr = rng.normal(size=(m, m))
            full = Mr @ Mr.T + 0.5 * np.eye(m)
            o = sls[1 - i]
            R[i, k, sls[i], sls[i]] = full[sls[i], sls[i]]
            R[i, k, o, o] = full[o, o]  # player i pays for the other's input, not for the cross term
        r[i] = rng.normal(size=(N, m))
    sol = solve_lq_game(A, B, Q, q, R, r, [m1, m2])
    for i in range(2):
        me, other = sls[i], sls[1 - i]
        Kb, gb = _best_response_lqr(A, B, Q[i], q[i], R[i], r[i], sol.K[:, other], sol.g[:, other], me, other)
        assert sol.K[:, me] == pytest.approx(Kb, abs=1e-8)
        assert sol.g[:, me] == pytest.approx(gb, abs=1e-8)


def test_clamped_inputs_stay_within_their_bounds_with_zero_feedback() -> None:
    rng = np.random.default_rng(2)
    A, B, Q, q, R, r = _random_lq(rng, N=10, n=3, m=2)
    q *= 50.0  # a strong pull: the unconstrained feed-forward leaves the bounds
    free = solve_lq_game(A, B, Q[None], q[None], R[None], r[None], [2])
    lo, hi = -0.1 * np.ones((10, 2)), 0.1 * np.ones((10, 2))
    assert np.any((free.g < lo) | (free.g > hi)), "the test needs active bounds"
    sol = solve_lq_game(A, B, Q[None], q[None], R[None], r[None], [2], du_lo=lo, du_hi=hi)
    assert np.all(sol.g >= lo - 1e-12) and np.all(sol.g <= hi + 1e-12)
    at_bound = (np.abs(sol.g - lo) < 1e-12) | (np.abs(sol.g - hi) < 1e-12)
    assert at_bound.any()
    assert np.abs(sol.K[at_bound]).max() == 0.0


def test_shape_errors_name_the_array() -> None:
    rng = np.random.default_rng(0)
    A, B, Q, q, R, r = _random_lq(rng, N=4, n=3, m=2)
    with pytest.raises(ProblemDefinitionError, match="Q must have shape"):
        solve_lq_game(A, B, Q, q[None], R[None], r[None], [2])
    with pytest.raises(ProblemDefinitionError, match="player_inputs"):
        solve_lq_game(A, B, Q[None], q[None], R[None], r[None], [1])
