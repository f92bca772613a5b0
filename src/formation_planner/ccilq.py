"""Chance-constrained iterative linear-quadratic games (CCILQ, seed §2): the pure solver.

Entry points
------------
:class:`CcilqProblem`
    One game as arrays: R unicycle robots (players), horizon N, the seed's cost terms C1–C4 per player,
    polygonal obstacles, separations, process noise ``W`` and risk levels ``epsilon``, ``delta``.
:func:`solve_ccilq`
    Algorithm 1 of the seed: augmented-Lagrangian outer loop on the chance-constraint residuals, inner
    iLQ loop (linearise, quadratise, feedback-Nash LQ game, OSQP-feasible trajectory update, line
    search). Returns a :class:`CcilqResult` (policy ``u = -K x + g``, nominal, covariances, iteration
    counts, largest residual) whose :class:`CcilqStatus` says honestly whether it converged;
    :class:`CcilqWarmStart` carries multipliers, gains and the OSQP workspaces to the next replan.
:func:`solve_lq_game`
    Feedback Nash equilibrium of a finite-horizon LQ game by the coupled Riccati recursion.
:func:`lqr_reference`
    Textbook finite-horizon LQR (one player), the independent reference of the tests.
:func:`propagate_covariance`
    ``Sigma_{k+1} = (A_k - B_k K_k) Sigma_k (A_k - B_k K_k)^T + W`` (closed loop).
:func:`chance_tightening`, :func:`gaussian_quantile`
    The deterministic reformulation ``z_{1-eps} sqrt(a^T Sigma a)`` of a linearised chance constraint.
:func:`polygon_distance`
    Signed distance to a convex polygon and its gradient, batched.
:func:`monte_carlo`, :class:`MonteCarloReport`, :func:`clopper_pearson`
    Noisy closed-loop rollouts of a solved game under its policy: the violation rate of every chance
    constraint, with one-sided Clopper–Pearson bounds.

Model (seed eq. 5)
------------------
Joint state ``x = (x_1, y_1, theta_1, ..., x_R, y_R, theta_R)`` (n = 3R), player ``i`` controls
``u_i = (v_i, omega_i)`` (m = 2R in all). Each robot follows the unicycle of
:mod:`formation_planner.dynamics`, with Euler steps (the seed's eq. 5, ``CcilqProblem.midpoint``
False, the planner's default) or midpoint steps (the heading at mid-step: the chord a turning
robot really drives; ``discretisation: midpoint`` in the planner settings); around a
nominal ``(x_bar, u_bar)`` it is the linear system ``dx_{k+1} = A_k dx_k + B_k du_k + w_k`` with
``w_k ~ N(0, W)`` (``W`` block-diagonal per robot).

Costs (seed eq. 6, built from the terms of §3.2.2)
--------------------------------------------------
Player ``i`` minimises, over steps ``k = 0..N-1``::

    w_goal ||p_i,k+1 - g_i,k+1||^2 + w_smooth ||(x_i,k+1 - x_i,k) / dt||^2 + w_ref ||p_i,k+1 - ref_i,k+1||^2
    + [follower] w_leader ||p_i,k+1 - p_L,k+1 - r_i||^2

*Interpretation of C2.* The seed's smoothness term ``||x_{k+1} - x_k||^2`` is taken per second of plan
rather than per step, ``||(x_{k+1} - x_k) / dt||^2 = v^2 + omega^2`` for the unicycle (1 m per rad, as
the seed's unweighted state): the weights then mean the same whatever the step, and with the seed's
weights the control cost is of the order of the goal cost (the literal per-step form makes inputs
``1 / dt^2`` cheaper: a deadbeat game whose steps no linearisation can follow). Each player's cost
also carries the augmented-Lagrangian and soft-margin terms of the constraints it owns. The
follower's C4 term depends on the leader's state, which it does not control: a genuine game.

Chance constraints (seed eq. 7–8)
---------------------------------
*Interpretation of eq. 7.* The obstacle is the set ``{p : L p <= b}``; "avoid" means the robot stays
outside it, i.e. some face is violated, ``max_f (l_f . p - b_f) > 0``. With the robot's body we ask
``P(sd(p_k) >= c_k) >= 1 - epsilon`` where ``sd`` is the Euclidean signed distance to the raw polygon
and ``c_k`` its clearance target (radius + margin). This equals the signed distance of the polygon
inflated (rounded Minkowski sum) by ``c_k`` being positive, so corners are rounded, not squared.

*Linearisation.* Against the signed distance: ``sd(p) ~ sd(p_bar) + n^T (p - p_bar)`` where ``n`` is
the unit vector from the nearest boundary point (outside) or the normal of the least-violated face
(inside). The signed distance of a convex set is convex, so this linearisation is a global lower
bound: ``sd(p) >= sd(p_bar) + n^T (p - p_bar)`` everywhere. For Gaussian ``p ~ N(p_bar, Sigma_p)``,
``P(sd(p) >= c) >= P(n^T p >= c - sd(p_bar) + n^T p_bar) = Phi((sd(p_bar) - c) / sigma)`` with
``sigma = sqrt(n^T Sigma_p n)``, hence the deterministic, *conservative* reformulation::

    sd(p_bar) - c - z_{1-eps} sqrt(n^T Sigma_p n) >= 0,      z_{1-eps} = Phi^{-1}(1 - eps).

*Separations.* ``P(||p_i - p_j|| >= d) >= 1 - delta`` the same way: the norm is convex, ``eta`` is the unit
vector between the nominal positions and the relative position's covariance is
``Sigma_ii + Sigma_jj - Sigma_ij - Sigma_ji`` of the *joint* closed-loop covariance, so the feedback
coupling between robots enters::

    ||r_bar|| - d - z_{1-delta} sqrt(eta^T Sigma_r eta) >= 0.

*Covariance.* Propagated through the closed-loop feedback policy of the current LQ game,
``Sigma_{k+1} = (A_k - B_k K_k) Sigma_k (A_k - B_k K_k)^T + W``, ``Sigma_0 = 0`` (the state is measured).
The covariances are held fixed during an inner loop (the back-offs then follow only the constraint
directions) and recomputed from the latest policy at every outer iteration, where the residuals are
judged: the returned residual is that of the returned policy's own covariances.

Solver (seed Algorithm 1)
-------------------------
*Outer loop*: augmented Lagrangian on the residuals ``h = c + z sigma - g(x_bar)`` (positive when
violated) of every chance constraint at every step. Player ``i``'s running cost carries
``(1 / 2 mu) (max(0, lambda + mu h)^2 - lambda^2)`` for each constraint it owns (Gauss–Newton Hessian
``mu grad h grad h^T`` where active; the game aims ``interior_offset`` inside): an obstacle constraint
is owned by its robot, a separation by the robot that yields (by default the one of larger index).
Schedule, after each converged inner loop: recompute the covariances of the current policy (the
back-offs never shrink within a solve, so the loop terminates); stop if the largest residual is at
most ``residual_tolerance``; else ``lambda <- max(0, lambda + mu h)`` and, when the largest residual did
not fall below ``al_decrease`` times the previous one, ``mu <- min(al_growth mu, al_penalty_max)``
(defaults: ``mu_0 = 10``, times 10 unless the residual fell 4-fold, at most ``1e6``, 6 outer
iterations).

*Inner loop* (one iteration):

1. linearise the dynamics (``A_k``, ``B_k``) and the constraints (``n``, ``eta``) around the nominal;
2. quadratise every player's cost (Gauss–Newton, with the Lagrangian terms and a Levenberg–Marquardt
   damping of each player's own state update);
3. solve the feedback-Nash LQ game by the coupled Riccati recursion (:func:`solve_lq_game`, Başar &
   Olsder, Cor. 6.1): gains ``K_k`` and feed-forward ``g_k`` of ``du = -K dx + g``, the feed-forward
   clamped a little inside the input limits (the active-set step of control-limited DDP);
4. roll the linear model out under that policy: the game's proposed update ``(dx*, du*)``;
5. **OSQP**: make the update feasible for the inner step's hard constraints, robot by robot in
   priority order (:func:`_solve_step_qps`): a robot first tries its *free* step, the game's policy
   given the others' updates so far; if that satisfies every linearised row (``v_min <= v <= v_max``,
   ``|omega| <= omega_max``, the arena, the trust region, the tightened chance constraints against the
   obstacles and against the robots it yields to) it is the QP's solution and OSQP is not called;
   otherwise OSQP finds the feasible update of least *regret*
   ``sum_k (du_k + K_i,k dx_k - g_i,k)^T H_i,k (...) / 2`` (``H_i,k = R_ii + B_i^T Z_i,k+1 B_i``, the robot's
   own stage Hessian: with the others on their policies this is exactly the robot's quadratic cost
   model minus its Nash value). Each constraint group (one obstacle, one other robot) has a slack
   with a linear and a quadratic penalty so that the QP is always feasible; any slack used shows up as
   a residual. The QP's input variables are deviations from a stiff stabilising feedback (a change of
   variables that keeps OSQP's ADMM iterations low); each robot's QP has a fixed sparsity pattern, is
   built once per problem size, then only ``update``-d and warm-started from the previous iterate
   (across replans, from the previous replan's solution shifted by the elapsed steps);
6. line search: nonlinear rollouts ``u = clip(u_bar + a du - K (x - x_bar - a dx))`` for the
   step lengths ``line_search`` in one batched rollout; the merit is the sum of the players' costs
   (with their Lagrangian terms) plus ``violation_weight`` times each constraint group's largest
   violation. The best step that lowers the merit is taken (a full step widens the trust region and
   lowers the damping, a short one does the opposite); none, after a solved QP, means the inner loop
   is stationary. The inner loop has converged when the accepted step changes no input by more than
   ``step_tolerance`` of its limit or the merit by less than ``cost_tolerance``.

The returned plan is the last accepted nominal: an exact rollout (the problem's steps) of inputs within
the limits.

Units: metres, radians, seconds. Arrays: R robots, N steps, O obstacles.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from enum import Enum
from functools import lru_cache
from statistics import NormalDist
from typing import Any

import numpy as np
import osqp
from numpy.typing import NDArray
from scipy import sparse
from scipy.linalg.lapack import dgesv as _dgesv

from jetbot_driver.controller import VelocityLimits

from .exceptions import ProblemDefinitionError
from .geometry import ConvexPolygon
from .settings import CcilqSettings
from .tracking_covariance import tracking_moments

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]
#: The tracking error's moments at the samples: the joint covariance (N+1, n, n) and the expected
#: error (R, N+1, 3) (None: zero, the game model).
_Moments = tuple[FloatArray, FloatArray | None]

#: OSQP statuses whose ``x`` is usable as a search direction (solved, inaccurate, iteration or time limit).
_QP_USABLE = {
    osqp.SolverStatus.OSQP_SOLVED,
    osqp.SolverStatus.OSQP_SOLVED_INACCURATE,
    osqp.SolverStatus.OSQP_MAX_ITER_REACHED,
    osqp.SolverStatus.OSQP_TIME_LIMIT_REACHED,
}


# ---------------------------------------------------------------------------------------------------
# Geometry and chance-constraint helpers
# ---------------------------------------------------------------------------------------------------


def polygon_distance(points: FloatArray, poly: ConvexPolygon) -> tuple[FloatArray, FloatArray]:
    """Signed distance to ``poly`` and its gradient for points (P, 2).

    Returns
    -------
    sd : ndarray, shape (P,)
        Euclidean signed distance, m (positive outside, negative inside).
    grad : ndarray, shape (P, 2)
        Unit gradient: from the nearest boundary point towards the point (outside), the normal of the
        least-violated face (inside, or on the boundary).
    """
    P = np.asarray(points, dtype=float).reshape(-1, 2)
    V = poly.vertices
    E = np.roll(V, -1, axis=0) - V  # (F, 2)
    AP = P[:, None, :] - V[None, :, :]  # (P, F, 2)
    t = np.clip(np.einsum("pfd,fd->pf", AP, E) / np.sum(E * E, axis=1), 0.0, 1.0)
    diff = AP - t[:, :, None] * E[None]  # point minus closest point of each edge
    d2 = np.einsum("pfd,pfd->pf", diff, diff)
    f = np.argmin(d2, axis=1)
    idx = np.arange(len(P))
    dist = np.sqrt(d2[idx, f])
    depth = P @ poly.normals.T - poly.offsets  # (P, F), all < 0 inside
    fmax = np.argmax(depth, axis=1)
    inside = depth[idx, fmax] <= 0.0
    sd = np.where(inside, depth[idx, fmax], dist)
    with np.errstate(invalid="ignore", divide="ignore"):
        g_out = diff[idx, f] / dist[:, None]
    grad = np.where((inside | (dist < 1e-12))[:, None], poly.normals[fmax], g_out)
    return np.asarray(sd), np.asarray(grad)


def gaussian_quantile(risk: float) -> float:
    """``z = Phi^{-1}(1 - risk)``: the standard normal quantile of a one-sided chance constraint."""
    if not 0.0 < risk < 1.0:
        raise ProblemDefinitionError(f"a risk level must lie in (0, 1), got {risk}")
    return float(NormalDist().inv_cdf(1.0 - risk))


def chance_tightening(direction: FloatArray, cov: FloatArray, risk: float) -> FloatArray:
    """Back-off ``z_{1-risk} sqrt(a^T Sigma a)`` of the linear chance constraint ``a^T p >= c``.

    For ``p ~ N(p_bar, Sigma)``, ``P(a^T p >= c) >= 1 - risk`` holds exactly when
    ``a^T p_bar - c >= z_{1-risk} sqrt(a^T Sigma a)``.

    Parameters
    ----------
    direction : ndarray, shape (..., d)
        Constraint directions ``a``.
    cov : ndarray, shape (..., d, d)
        Covariances (broadcast against ``direction``).
    risk : float
        Allowed violation probability, in (0, 1).

    Returns
    -------
    ndarray, shape (...)
        The back-off, in the units of ``a^T p``.
    """
    a = np.asarray(direction, dtype=float)
    var = np.einsum("...i,...ij,...j->...", a, np.asarray(cov, dtype=float), a)
    return np.asarray(gaussian_quantile(risk) * np.sqrt(np.maximum(var, 0.0)))


def propagate_covariance(F: FloatArray, W: FloatArray, sigma0: FloatArray | None = None) -> FloatArray:
    """Closed-loop covariances ``Sigma_{k+1} = F_k Sigma_k F_k^T + W``, ``F_k = A_k - B_k K_k``.

    Parameters
    ----------
    F : ndarray, shape (N, n, n)
        Closed-loop transition matrices.
    W : ndarray, shape (n, n)
        Process-noise covariance per step.
    sigma0 : ndarray, shape (n, n), optional
        Initial covariance (default zero: a measured state).

    Returns
    -------
    ndarray, shape (N+1, n, n)
    """
    N, n, _ = F.shape
    out = np.empty((N + 1, n, n))
    out[0] = 0.0 if sigma0 is None else sigma0
    for k in range(N):
        out[k + 1] = F[k] @ out[k] @ F[k].T + W
    return out


# ---------------------------------------------------------------------------------------------------
# LQ games
# ---------------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class LqGameSolution:
    """Feedback Nash equilibrium of a finite-horizon LQ game (:func:`solve_lq_game`).

    Attributes
    ----------
    K : ndarray, shape (N, m, n)
        Feedback gains of the stacked inputs of all players: ``u_k = -K_k x_k + g_k``.
    g : ndarray, shape (N, m)
        Feed-forward terms.
    Z : ndarray, shape (M, N+1, n, n)
        Each player's value-function Hessian ``V_i,k(x) = x^T Z x / 2 + zeta^T x + const``.
    zeta : ndarray, shape (M, N+1, n)
        Each player's value-function gradient at ``x = 0``.
    F : ndarray, shape (N, n, n)
        Closed-loop transition ``A_k - B_k K_k``.
    S : ndarray, shape (N, m, m)
        The stacked stage matrices of the coupled first-order conditions (row block ``i`` is player
        ``i``'s ``R_i[i, :] + B_i^T Z_i,k+1 B``); its diagonal blocks are the players' own Hessians.
    """

    K: FloatArray
    g: FloatArray
    Z: FloatArray
    zeta: FloatArray
    F: FloatArray
    S: FloatArray


def solve_lq_game(
    A: FloatArray,
    B: FloatArray,
    Q: FloatArray,
    q: FloatArray,
    R: FloatArray,
    r: FloatArray,
    player_inputs: Sequence[int],
    c: FloatArray | None = None,
    du_lo: FloatArray | None = None,
    du_hi: FloatArray | None = None,
) -> LqGameSolution:
    """Feedback Nash equilibrium of ``x_{k+1} = A_k x_k + B_k u_k + c_k`` by the coupled Riccati recursion.

    Player ``i`` controls the inputs ``u[idx_i]`` (consecutive blocks of sizes ``player_inputs``) and
    minimises ``sum_{k<N} (x^T Q_i,k x / 2 + q_i,k^T x + u^T R_i,k u / 2 + r_i,k^T u) + x_N^T Q_i,N x_N / 2 +
    q_i,N^T x_N``. At every stage, given the players' value functions ``V_i,k+1``, the stage game's
    first-order conditions ``d/du_i [stage cost_i + V_i,k+1(A x + B u + c)] = 0`` for all ``i`` are
    linear in ``u``; stacking them gives ``S_k u = -Y_k x - y_k``, so ``K_k = S_k^{-1} Y_k`` and
    ``g_k = -S_k^{-1} y_k`` (Başar & Olsder, *Dynamic Noncooperative Game Theory*, Cor. 6.1). Then::

        F = A - B K,  beta = B g + c
        Z_i = Q_i + K^T R_i K + F^T Z_i' F
        zeta_i = q_i - K^T (R_i g + r_i) + F^T (Z_i' beta + zeta_i')

    Parameters
    ----------
    A : ndarray, shape (N, n, n)
    B : ndarray, shape (N, n, m)
    Q : ndarray, shape (M, N+1, n, n)
    q : ndarray, shape (M, N+1, n)
    R : ndarray, shape (M, N, m, m)
        Each player's Hessian in the *stacked* input (its own block must make ``S`` invertible).
    r : ndarray, shape (M, N, m)
    player_inputs : sequence of M ints
        Input dimension of each player (sum m).
    c : ndarray, shape (N, n), optional
        Affine term of the dynamics.
    du_lo, du_hi : ndarray, shape (N, m), optional
        Bounds on the inputs (the input limits minus the nominal inputs, in an iLQ step). An input
        whose stage-equilibrium feed-forward ``g`` leaves its bounds is clamped there (its feedback row
        is zero) and the other inputs' stage equilibrium is solved again with it fixed: the active-set
        step of control-limited DDP (Tassa, Mansard & Todorov 2014) applied to the stage game. Without
        bounds the recursion is the plain feedback Nash one.

    Raises
    ------
    ProblemDefinitionError
        On inconsistent shapes (named in the message).
    numpy.linalg.LinAlgError
        When a stage system ``S_k`` is singular (no unique stage equilibrium).
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    N, n, _ = A.shape
    m = B.shape[2]
    dims = [int(d) for d in player_inputs]
    M = len(dims)
    want = {
        "A": (A, (N, n, n)),
        "B": (B, (N, n, m)),
        "Q": (Q, (M, N + 1, n, n)),
        "q": (q, (M, N + 1, n)),
        "R": (R, (M, N, m, m)),
        "r": (r, (M, N, m)),
    }
    for name, (arr, shape) in want.items():
        if np.shape(arr) != shape:
            raise ProblemDefinitionError(
                f"solve_lq_game: {name} must have shape {shape}, got {np.shape(arr)}"
            )
    if sum(dims) != m or min(dims, default=0) < 1:
        raise ProblemDefinitionError(
            f"solve_lq_game: player_inputs {dims} must be positive and sum to m = {m}"
        )
    if c is not None and np.shape(c) != (N, n):
        raise ProblemDefinitionError(f"solve_lq_game: c must have shape {(N, n)}, got {np.shape(c)}")
    for name, bnd in (("du_lo", du_lo), ("du_hi", du_hi)):
        if bnd is not None and np.shape(bnd) != (N, m):
            raise ProblemDefinitionError(
                f"solve_lq_game: {name} must have shape {(N, m)}, got {np.shape(bnd)}"
            )
    pidx = np.repeat(np.arange(M), dims)  # owner of each stacked input row
    rows = np.arange(m)
    K = np.empty((N, m, n))
    g = np.empty((N, m))
    Z = np.empty((M, N + 1, n, n))
    zeta = np.empty((M, N + 1, n))
    F = np.empty((N, n, n))
    S_all = np.empty((N, m, m))
    # each input row's own player's R row and r entry, for every step: (N, m, m), (N, m)
    R_own = np.asarray(R).transpose(1, 0, 2, 3)[:, pidx, rows]
    r_own = np.asarray(r).transpose(1, 0, 2)[:, pidx, rows]
    Z[:, N] = Q[:, N]
    zeta[:, N] = q[:, N]
    Zp = Z[:, N]
    zp = zeta[:, N]
    rhs = np.empty((m, n + 1))
    bounded = du_lo is not None and du_hi is not None
    for k in range(N - 1, -1, -1):
        Ak, Bk = A[k], B[k]
        Rk = R[:, k]
        ZB = Zp @ Bk  # (M, n, m); Z symmetric, so row rho of B^T Z_owner is column rho of Z_owner B
        BtZ = ZB[pidx, :, rows]  # (m, n)
        S = BtZ @ Bk + R_own[k]
        rhs[:, :n] = BtZ @ Ak
        lin = (zp @ Bk)[pidx, rows] + r_own[k]
        if c is not None:
            lin = lin + BtZ @ c[k]
        rhs[:, n] = lin
        sol = _lapack_solve(S, rhs)
        if bounded:
            assert du_lo is not None and du_hi is not None
            gk0 = -sol[:, n]
            clamp = (gk0 < du_lo[k]) | (gk0 > du_hi[k])
            if clamp.any():
                # clamped rows: u_rho = the bound (K row 0); the free rows keep their conditions
                Sc = S.copy()
                Sc[clamp] = 0.0
                Sc[clamp, rows[clamp]] = 1.0
                rc = rhs.copy()
                rc[clamp, :n] = 0.0
                rc[clamp, n] = -np.clip(gk0[clamp], du_lo[k][clamp], du_hi[k][clamp])
                sol = _lapack_solve(Sc, rc)
        Kk = sol[:, :n]
        gk = -sol[:, n]
        Fk = Ak - Bk @ Kk
        beta = Bk @ gk if c is None else Bk @ gk + c[k]
        RK = Rk @ Kk  # (M, m, n)
        Z[:, k] = Q[:, k] + Kk.T @ RK + Fk.T @ (Zp @ Fk)
        zeta[:, k] = q[:, k] - (Rk @ gk + r[:, k]) @ Kk + (Zp @ beta + zp) @ Fk
        K[k], g[k], F[k], S_all[k] = Kk, gk, Fk, S
        Zp = Z[:, k]
        zp = zeta[:, k]
    return LqGameSolution(K=K, g=g, Z=Z, zeta=zeta, F=F, S=S_all)


def _lapack_solve(a: FloatArray, b: FloatArray) -> FloatArray:
    """``a^-1 b`` for a small square ``a`` by LAPACK ``gesv`` (less call overhead than ``numpy.linalg``).

    Raises ``numpy.linalg.LinAlgError`` when ``a`` is singular."""
    _, _, x, info = _dgesv(a, b)
    if info != 0:
        raise np.linalg.LinAlgError(f"singular stage system (LAPACK gesv info {info})")
    return np.asarray(x)


def lqr_reference(
    A: FloatArray, B: FloatArray, Q: FloatArray, q: FloatArray, R: FloatArray, r: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Finite-horizon LQR by the textbook backward Riccati recursion (one player; the tests' reference).

    Minimises ``sum_{k<N} (x^T Q_k x / 2 + q_k^T x + u^T R_k u / 2 + r_k^T u) + x_N^T Q_N x_N / 2 +
    q_N^T x_N`` subject to ``x_{k+1} = A_k x_k + B_k u_k``, with ``Qxx = Q + A^T P A``,
    ``Quu = R + B^T P B``, ``Qux = B^T P A``, ``K = Quu^{-1} Qux``, ``g = -Quu^{-1} (r + B^T p)``,
    ``P = Qxx - Qux^T K``, ``p = q + A^T p' - Qux^T Quu^{-1} (r + B^T p')``.

    Parameters
    ----------
    A : (N, n, n), B : (N, n, m), Q : (N+1, n, n), q : (N+1, n), R : (N, m, m), r : (N, m)

    Returns
    -------
    K : (N, m, n), g : (N, m), P : (N+1, n, n), p : (N+1, n)
        ``u_k = -K_k x_k + g_k``; the cost-to-go is ``x^T P_k x / 2 + p_k^T x + const``.
    """
    N, n, _ = A.shape
    m = B.shape[2]
    K = np.zeros((N, m, n))
    g = np.zeros((N, m))
    P = np.zeros((N + 1, n, n))
    p = np.zeros((N + 1, n))
    P[N], p[N] = Q[N], q[N]
    for k in range(N - 1, -1, -1):
        Qxx = Q[k] + A[k].T @ P[k + 1] @ A[k]
        Quu = R[k] + B[k].T @ P[k + 1] @ B[k]
        Qux = B[k].T @ P[k + 1] @ A[k]
        qx = q[k] + A[k].T @ p[k + 1]
        qu = r[k] + B[k].T @ p[k + 1]
        K[k] = np.linalg.solve(Quu, Qux)
        g[k] = -np.linalg.solve(Quu, qu)
        P[k] = Qxx - Qux.T @ K[k]
        p[k] = qx + Qux.T @ g[k]
    return K, g, P, p


# ---------------------------------------------------------------------------------------------------
# Problem, warm start, result
# ---------------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class CcilqProblem:
    """One CCILQ game (R robots, horizon N, O obstacles).

    Attributes
    ----------
    dt : float
        Step, s.
    x0 : ndarray, shape (R, 3)
        Measured ``(x, y, theta)`` at step 0 (theta on the branch of ``initial_inputs``' rollout).
    initial_inputs : ndarray, shape (R, N, 2)
        Inputs whose rollout is the first nominal trajectory (clipped to the limits).
    goal_targets : ndarray, shape (R, N, 2)
        C1 target of each robot at steps 1..N, m.
    reference : ndarray, shape (R, N, 2)
        C3 reference positions at steps 1..N, m.
    leader : int
        Index of the formation leader.
    offsets : ndarray, shape (R, 2)
        World-frame offset ``r_lf`` of each follower from the leader (C4), m.
    followers : ndarray of bool, shape (R,)
        Which robots carry a C4 term.
    weights : tuple (goal, smooth, ref, leader)
        The seed's weights of C1–C4.
    v_min, v_max, omega_max : float
        Input limits, m/s and rad/s.
    pos_lo, pos_hi : ndarray, shape (R, 2)
        Bounds of each robot's centre (the arena shrunk by its radius), m.
    obstacles : tuple of ConvexPolygon
        Raw obstacles (interiors ``{p : L p < b}``), where they are at the plan's start.
    obstacle_clearance : ndarray, shape (R, O, N)
        Hard clearance target ``c`` of each robot from each obstacle at steps 1..N (the chance
        constraint is ``P(sd >= c) >= 1 - epsilon``), m; ``-inf`` disables one.
    obstacle_soft : ndarray, shape (R, O, N)
        Soft clearance target (``>= obstacle_clearance``), penalised with ``soft_weight``, m.
    pair_distance : ndarray, shape (R, R, N)
        Hard separation target ``d`` of each pair (upper triangle, ``i < j``) at steps 1..N, m.
    pair_soft : ndarray, shape (R, R, N)
        Soft separation target, m.
    noise : ndarray, shape (R, 3, 3)
        Process-noise covariance ``W`` of each robot per step (m^2, rad^2).
    epsilon, delta : float
        Allowed violation probabilities of an obstacle and of a separation constraint per step.
    pair_owner : ndarray, shape (R, R), optional
        ``pair_owner[i, j] > 0``: robot ``i`` yields to robot ``j``: the separation (i, j) is in player
        ``i``'s cost (with that weight) and in its trajectory-update QP, against ``j``'s update. Both
        ``(i, j)`` and ``(j, i)`` set: shared. Default: the robot of larger index yields.
    soft_weight : float
        Weight of the soft clearance penalty, per m^2 per step.
    obstacle_velocities : ndarray, shape (O, 2), optional
        Constant velocities of the obstacles, m/s (default: static): at step k an obstacle is where it
        is at the start moved by ``k dt`` times its velocity.
    midpoint : bool
        Unicycle steps with the heading at mid-step (``x+ = x + dt v cos(phi + dt omega / 2)``, see
        :func:`formation_planner.dynamics.midpoint_step`), the chord a real turning robot drives;
        False: the seed's Euler steps (eq. 5 / 14).
    backoff_scale : float
        Factor on every chance back-off ``z sigma`` (1: the chance constraints as stated; below 1 a
        deliberately weaker tightening, the negative control of a Monte Carlo check).
    """

    dt: float
    x0: FloatArray
    initial_inputs: FloatArray
    goal_targets: FloatArray
    reference: FloatArray
    leader: int
    offsets: FloatArray
    followers: BoolArray
    weights: tuple[float, float, float, float]
    v_min: float
    v_max: float
    omega_max: float
    pos_lo: FloatArray
    pos_hi: FloatArray
    obstacles: tuple[ConvexPolygon, ...]
    obstacle_clearance: FloatArray
    obstacle_soft: FloatArray
    pair_distance: FloatArray
    pair_soft: FloatArray
    noise: FloatArray
    epsilon: float = 0.05
    delta: float = 0.05
    pair_owner: FloatArray | None = None
    soft_weight: float = 0.0
    midpoint: bool = False
    obstacle_velocities: FloatArray | None = None
    backoff_scale: float = 1.0

    @property
    def n_robots(self) -> int:
        return int(self.x0.shape[0])

    @property
    def horizon(self) -> int:
        return int(self.initial_inputs.shape[1])

    def check(self) -> None:
        """Raise :class:`ProblemDefinitionError` naming any array whose shape or value is wrong."""
        R = self.x0.shape[0] if np.ndim(self.x0) == 2 else -1
        N = self.initial_inputs.shape[1] if np.ndim(self.initial_inputs) == 3 else -1
        n_obs = len(self.obstacles)
        want: dict[str, tuple[Any, tuple[int, ...]]] = {
            "x0": (self.x0, (R, 3)),
            "initial_inputs": (self.initial_inputs, (R, N, 2)),
            "goal_targets": (self.goal_targets, (R, N, 2)),
            "reference": (self.reference, (R, N, 2)),
            "offsets": (self.offsets, (R, 2)),
            "followers": (self.followers, (R,)),
            "pos_lo": (self.pos_lo, (R, 2)),
            "pos_hi": (self.pos_hi, (R, 2)),
            "obstacle_clearance": (self.obstacle_clearance, (R, n_obs, N)),
            "obstacle_soft": (self.obstacle_soft, (R, n_obs, N)),
            "pair_distance": (self.pair_distance, (R, R, N)),
            "pair_soft": (self.pair_soft, (R, R, N)),
            "noise": (self.noise, (R, 3, 3)),
        }
        if self.pair_owner is not None:
            want["pair_owner"] = (self.pair_owner, (R, R))
        if R < 1 or N < 1:
            raise ProblemDefinitionError(
                f"CcilqProblem needs x0 (R, 3) and initial_inputs (R, N, 2) with R, N >= 1, got "
                f"{np.shape(self.x0)} and {np.shape(self.initial_inputs)}"
            )
        for name, (arr, shape) in want.items():
            if np.shape(arr) != shape:
                raise ProblemDefinitionError(
                    f"CcilqProblem.{name} must have shape {shape}, got {np.shape(arr)}"
                )
            a = np.asarray(arr, dtype=float)
            ok = ~np.isnan(a) if name.startswith(("obstacle_", "pair_")) else np.isfinite(a)
            if not np.all(ok):
                raise ProblemDefinitionError(f"CcilqProblem.{name} contains NaN or infinite values")
        if not (self.dt > 0 and self.v_max > 0 and self.omega_max > 0 and self.v_min <= 0):
            raise ProblemDefinitionError(
                f"CcilqProblem needs dt > 0, v_min <= 0 < v_max, omega_max > 0; got dt={self.dt}, "
                f"v=[{self.v_min}, {self.v_max}], omega_max={self.omega_max}"
            )
        if not 0 <= self.leader < R:
            raise ProblemDefinitionError(
                f"CcilqProblem.leader must index one of {R} robots, got {self.leader}"
            )
        if len(self.weights) != 4 or min(self.weights) < 0 or self.weights[1] <= 0:
            raise ProblemDefinitionError(
                f"CcilqProblem.weights must be 4 non-negative numbers (goal, smooth, ref, leader) with "
                f"smooth > 0 (it is the control cost), got {self.weights}"
            )
        if not (0 < self.epsilon < 0.5 and 0 < self.delta < 0.5):
            raise ProblemDefinitionError(
                f"CcilqProblem.epsilon and delta must lie in (0, 0.5), got {self.epsilon}, {self.delta}"
            )
        if not (math.isfinite(self.backoff_scale) and self.backoff_scale >= 0):
            raise ProblemDefinitionError(
                f"CcilqProblem.backoff_scale must be finite and >= 0, got {self.backoff_scale}"
            )
        if np.any(self.pos_lo > self.pos_hi):
            raise ProblemDefinitionError(f"CcilqProblem.pos_lo {self.pos_lo.tolist()} exceeds pos_hi")


class CcilqStatus(str, Enum):
    """Outcome of :func:`solve_ccilq`."""

    CONVERGED = "converged"  # inner step below tolerance and every residual <= residual_tolerance
    ITERATION_LIMIT = "iteration_limit"  # stopped by the iteration cap, not converged
    TIME_LIMIT = "time_limit"  # stopped by the deadline, not converged
    FAILED = "failed"  # numerical failure before any accepted step: the plan is the initial rollout


@dataclass(eq=False)
class CcilqWarmStart:
    """What a receding-horizon replan carries over from the previous solve.

    Attributes
    ----------
    obstacle_multipliers : ndarray, shape (R, O, N)
    pair_multipliers : ndarray, shape (R, R, N)
    penalty : float
        Augmented-Lagrangian penalty ``mu``.
    gains : ndarray, shape (N, 2R, 3R)
        Feedback gains (for the first iteration's covariances).
    qp : object or None
        The OSQP workspace (reused through ``update`` when the problem size is unchanged).
    iteration_s : float
        Mean wall time of an inner iteration of the previous solve (its whole solve time over its
        iterations), s: the deadline check of the first iteration (one is started only with that much
        left; 0 after a solve that made none, so that the next one does).
    moments : tuple (covariances (N+1, 3R, 3R), tracking mean (R, N+1, 3) or None), optional
        The previous solve's tracking-error moments: the driver model's back-offs until the first
        accepted step (shifted with the plan they are moments of; every accepted step recomputes
        them for its nominal, and so does the residual check when no step was accepted).
    moments_s : float
        Wall time of the previous solve's last moments computation, s: kept back from the deadline
        for the final one.
    """

    obstacle_multipliers: FloatArray
    pair_multipliers: FloatArray
    penalty: float
    gains: FloatArray
    qp: _QpSet | None = None
    iteration_s: float = 0.0
    moments: _Moments | None = None
    moments_s: float = 0.0

    def shifted(self, steps: int) -> CcilqWarmStart:
        """The warm start moved ``steps`` samples forward in time (the last values repeated)."""
        s = max(0, int(steps))
        if s == 0:
            return self

        def sh(a: FloatArray, axis: int) -> FloatArray:
            n = a.shape[axis]
            idx = np.minimum(np.arange(n) + s, n - 1)
            return np.asarray(np.take(a, idx, axis=axis))

        mom = self.moments
        return replace(
            self,
            obstacle_multipliers=sh(self.obstacle_multipliers, 2),
            pair_multipliers=sh(self.pair_multipliers, 2),
            gains=sh(self.gains, 0),
            moments=None if mom is None else (sh(mom[0], 0), None if mom[1] is None else sh(mom[1], 1)),
        )


@dataclass(frozen=True, eq=False)
class CcilqResult:
    """Result of :func:`solve_ccilq`.

    Attributes
    ----------
    status : CcilqStatus
    states : ndarray, shape (R, N+1, 3)
        Nominal trajectory: the exact rollout (the problem's steps) of ``inputs`` from ``x0``.
    inputs : ndarray, shape (R, N, 2)
        Nominal inputs (within the limits).
    gains : ndarray, shape (N, 2R, 3R)
        Feedback gains ``K_k`` on the joint state.
    feedforward : ndarray, shape (N, 2R)
        ``g_k`` of the policy ``u_k = -K_k x_k + g_k`` (seed eq. 9) in absolute coordinates
        (``g_k = u_bar_k + K_k x_bar_k``).
    covariances : ndarray, shape (N+1, 3R, 3R)
        Closed-loop state covariances of the plan as executed (``covariance_model``: ``driver``, each
        robot's driver tracking the plan, block-diagonal; ``game``, under the policy above).
    tracking_mean : ndarray, shape (R, N+1, 3), or None
        The driver model's expected tracking error ``E[x] - x_bar`` at the samples (None for the game
        model, whose linearised mean error is zero).
    iterations, outer_iterations : int
        Inner iLQ iterations (game solves) and augmented-Lagrangian outer iterations.
    max_residual : float
        Largest tightened chance-constraint or arena residual of the nominal, m (0 when satisfied).
    converge_s : float or None
        Wall time from the call to convergence, s (None when it did not converge).
    solve_s : float
        Wall time of the whole call, s.
    message : str
    obstacle_multipliers, pair_multipliers : ndarray
        Final multipliers, shapes (R, O, N) and (R, R, N).
    penalty : float
    stats : dict
        ``qp_ms``, ``game_ms``, ``qp_failures``, ``line_search_rejects``, ``slack``...
    """

    status: CcilqStatus
    states: FloatArray
    inputs: FloatArray
    gains: FloatArray
    feedforward: FloatArray
    covariances: FloatArray
    iterations: int
    outer_iterations: int
    max_residual: float
    converge_s: float | None
    solve_s: float
    message: str
    obstacle_multipliers: FloatArray
    pair_multipliers: FloatArray
    penalty: float
    stats: dict[str, float] = field(default_factory=dict)
    qp: _QpSet | None = None
    tracking_mean: FloatArray | None = None

    @property
    def success(self) -> bool:
        """True when the solver converged to tolerance."""
        return self.status is CcilqStatus.CONVERGED

    def policy(self, k: int, x: FloatArray) -> FloatArray:
        """Inputs (R, 2) of the feedback policy ``u = -K_k x + g_k`` at step ``k`` for joint states (R, 3)."""
        xr = np.asarray(x, dtype=float).reshape(-1)
        return np.asarray((-self.gains[k] @ xr + self.feedforward[k]).reshape(-1, 2))

    def warm_start(self) -> CcilqWarmStart:
        """The warm start of the next replan (shift it with :meth:`CcilqWarmStart.shifted`)."""
        return CcilqWarmStart(
            self.obstacle_multipliers.copy(),
            self.pair_multipliers.copy(),
            self.penalty,
            self.gains.copy(),
            self.qp,
            self.stats.get("iteration_ms", 0.0) / 1e3 if self.iterations else 0.0,
            (self.covariances, self.tracking_mean),
            self.stats.get("moments_last_ms", 0.0) / 1e3,
        )


# ---------------------------------------------------------------------------------------------------
# The trajectory-update QP (fixed sparsity pattern, updated in place)
# ---------------------------------------------------------------------------------------------------


class _RobotQp:
    """OSQP problem of one robot's trajectory update ``z = (dx_1..dx_N, v_0..v_{N-1}, slacks)``.

    ``v_k = du_k + K^s_k dx_k`` is the input update relative to a stiff stabilising feedback ``K^s`` of
    the robot's own linearisation (a well-conditioned change of variables: the rows' sensitivities to
    ``v`` decay within a few steps, which keeps OSQP's iteration count low). Rows: the dynamics
    ``dx_{k+1} = (A_k - B_k K^s_k) dx_k + B_k v_k`` (equalities), the input limits
    ``v_min - u_bar <= v - K^s dx <= v_max - u_bar``, a box on every ``dx`` (arena and trust region),
    ``slack >= 0``, one row per step and obstacle ``n . dp + s_o >= rhs`` and one per step and other
    robot ``eta . dp + s_j >= rhs`` (inactive unless this robot yields to that one). The objective is the
    robot's regret ``(v + D dx - t)^T H (v + D dx - t) / 2`` (see :func:`_solve_step_qps`) plus the slack
    penalties. The sparsity pattern depends only on (N, O, R); values change through :meth:`solve`.
    """

    def __init__(self, N: int, n_obs: int, R: int, settings: CcilqSettings) -> None:
        self.N, self.n_obs, self.R = N, n_obs, R
        self.nx, self.nu = 3 * N, 2 * N
        self.ng = n_obs + (R - 1)
        nz = self.nx + self.nu + self.ng
        self.nz = nz
        k = np.arange(N)
        ix = 3 * k  # dx_{k+1}
        iu = self.nx + 2 * k  # v_k
        rows: list[IntArray] = []
        cols: list[IntArray] = []
        # -- dynamics rows 3k + a: +dx_{k+1}, -F_k dx_k (k >= 1), -B_k v_k
        self.dyn_rows = self.nx
        rows.append(np.arange(self.nx))
        cols.append(np.arange(self.nx))
        kf, af, bf = np.meshgrid(np.arange(1, N), np.arange(3), np.arange(3), indexing="ij")
        rows.append((3 * kf + af).ravel())
        cols.append((3 * (kf - 1) + bf).ravel())
        rows += [ix, ix + 1, ix + 2]
        cols += [iu, iu, iu + 1]
        r0 = self.nx
        # -- input rows r0 + 2k + a: v_k[a] - K^s_k[a, :] dx_k
        rows.append(r0 + np.arange(self.nu))
        cols.append(self.nx + np.arange(self.nu))
        ki, ai, bi = np.meshgrid(np.arange(1, N), np.arange(2), np.arange(3), indexing="ij")
        rows.append((r0 + 2 * ki + ai).ravel())
        cols.append((3 * (ki - 1) + bi).ravel())
        r0 += self.nu
        # -- boxes on dx and the slacks
        rows += [r0 + np.arange(self.nx), r0 + self.nx + np.arange(self.ng)]
        cols += [np.arange(self.nx), self.nx + self.nu + np.arange(self.ng)]
        r0 += self.nx + self.ng
        # -- obstacle rows (k, o), then pair rows (k, j)
        self.obs_row0 = r0
        ko, oo = np.meshgrid(k, np.arange(n_obs), indexing="ij")
        orow = r0 + (ko * n_obs + oo).ravel()
        rows += [orow, orow, orow]
        cols += [(3 * ko).ravel(), (3 * ko + 1).ravel(), self.nx + self.nu + oo.ravel()]
        r0 += N * n_obs
        self.pair_row0 = r0
        Ro = R - 1
        kp, jp = np.meshgrid(k, np.arange(Ro), indexing="ij")
        prow = r0 + (kp * Ro + jp).ravel()
        rows += [prow, prow, prow]
        cols += [(3 * kp).ravel(), (3 * kp + 1).ravel(), self.nx + self.nu + n_obs + jp.ravel()]
        r0 += N * Ro
        self.m = r0
        A = _pattern(np.concatenate(rows), np.concatenate(cols), (self.m, nz))
        self._A, self._Aperm = A
        # -- P (upper triangle): dx_k block (6), cross (dx_k, v_k) (6, k >= 1), v_k block (3), slacks
        ka = np.arange(1, N)
        tri = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]
        prow_l = [3 * (ka - 1) + a for a, _ in tri]
        pcol_l = [3 * (ka - 1) + b for _, b in tri]
        for a in range(3):
            for b in range(2):
                prow_l.append(3 * (ka - 1) + a)
                pcol_l.append(self.nx + 2 * ka + b)
        prow_l += [iu, iu, iu + 1, np.arange(self.nx), self.nx + self.nu + np.arange(self.ng)]
        pcol_l += [iu, iu + 1, iu + 1, np.arange(self.nx), self.nx + self.nu + np.arange(self.ng)]
        # the plain dx diagonal (regularisation) duplicates the block diagonals: drop those for k >= 1
        prow = np.concatenate(prow_l)
        pcol = np.concatenate(pcol_l)
        self._P, self._Pperm, self._Pslots = _pattern_sum(prow, pcol, (nz, nz))
        self._solver: Any = None
        self.settings = settings
        self.last_x: FloatArray | None = None
        self._pending: FloatArray | None = None
        self.calls = 0
        self.admm_iterations = 0

    def feasible(
        self, Ax: FloatArray, lo: FloatArray, hi: FloatArray, z: FloatArray, tol: float = 1e-7
    ) -> bool:
        """Whether ``z`` satisfies every row with the values ``Ax`` (slot order)."""
        self._A.data = Ax[self._Aperm]
        r = self._A @ z
        return bool(np.all(r >= lo - tol) and np.all(r <= hi + tol))

    def solve(
        self, Ax: FloatArray, Px: FloatArray, q: FloatArray, lo: FloatArray, hi: FloatArray, time_limit: float
    ) -> tuple[FloatArray | None, str]:
        """Solve with the values (in slot order); returns ``z`` (or None) and OSQP's status."""
        Axc = Ax[self._Aperm]
        Pxc = np.bincount(self._Pslots, weights=Px, minlength=len(self._P.data))[self._Pperm]
        s = self.settings
        if self._solver is None:
            A = self._A.copy()
            A.data = Axc
            P = self._P.copy()
            P.data = Pxc
            self._solver = osqp.OSQP()
            self._solver.setup(
                P,
                q,
                A,
                lo,
                hi,
                eps_abs=s.osqp_eps_abs,
                eps_rel=s.osqp_eps_rel,
                max_iter=s.osqp_max_iter,
                rho=s.osqp_rho,
                polishing=False,
                verbose=False,
                warm_starting=True,
                adaptive_rho=True,
                check_termination=5,
                time_limit=_osqp_time_limit(time_limit),
            )
        else:
            self._solver.update(q=q, l=lo, u=hi, Px=Pxc, Ax=Axc)
            self._solver.update_settings(time_limit=_osqp_time_limit(time_limit))
        if self._pending is not None:
            self._solver.warm_start(x=self._pending)
            self._pending = None
        res = self._solver.solve(raise_error=False)
        self.calls += 1
        self.admm_iterations += int(res.info.iter)
        status = osqp.SolverStatus(res.info.status_val)
        if status not in _QP_USABLE or res.x is None or not np.all(np.isfinite(res.x)):
            return None, str(res.info.status)
        self.last_x = np.asarray(res.x)
        return np.asarray(res.x), str(res.info.status)

    def remember(self, z: FloatArray) -> None:
        """Use ``z`` (an unconstrained step that needed no OSQP call) as the next warm start."""
        self._pending = z
        self.last_x = z

    def warm_shift(self, steps: int) -> None:
        """Shift the stored solution ``steps`` samples forward: OSQP's warm start of the next replan."""
        if self.last_x is None or steps <= 0:
            return
        N = self.N
        idx = np.minimum(np.arange(N) + steps, N - 1)
        x = self.last_x.copy()
        x[: self.nx] = x[: self.nx].reshape(N, 3)[idx].ravel()
        x[self.nx : self.nx + self.nu] = x[self.nx : self.nx + self.nu].reshape(N, 2)[idx].ravel()
        self._pending = x


def _osqp_time_limit(seconds: float) -> float:
    """OSQP's ``time_limit`` for ``seconds`` left (at least 0.1 ms; effectively none for ``inf``, the
    deterministic mode, where ``osqp_max_iter`` bounds the work)."""
    return max(seconds, 1e-4) if math.isfinite(seconds) else 1e10


def _pattern(row: IntArray, col: IntArray, shape: tuple[int, int]) -> tuple[Any, IntArray]:
    """A CSC matrix with the pattern ``(row, col)`` (no duplicates) and the map CSC slot -> value slot."""
    A = sparse.csc_matrix((np.arange(1, len(row) + 1, dtype=float), (row, col)), shape=shape)
    A.sort_indices()
    if A.nnz != len(row):
        raise AssertionError("duplicate entries in the QP pattern")  # a programming error
    return A, (A.data - 1).astype(np.int64)


def _pattern_sum(row: IntArray, col: IntArray, shape: tuple[int, int]) -> tuple[Any, IntArray, IntArray]:
    """Like :func:`_pattern` but duplicates are summed: returns the matrix, the map CSC slot -> unique
    slot and the map value slot -> unique slot (``bincount`` sums the values into unique slots)."""
    key = row.astype(np.int64) * shape[1] + col
    uniq, inv = np.unique(key, return_inverse=True)
    ur, uc = uniq // shape[1], uniq % shape[1]
    A = sparse.csc_matrix((np.arange(1, len(uniq) + 1, dtype=float), (ur, uc)), shape=shape)
    A.sort_indices()
    return A, (A.data - 1).astype(np.int64), inv.astype(np.int64)


@dataclass(eq=False)
class _QpSet:
    """One :class:`_RobotQp` per robot (the workspace a warm start carries across replans)."""

    R: int
    N: int
    n_obs: int
    robots: list[_RobotQp]

    @staticmethod
    def make(R: int, N: int, n_obs: int, settings: CcilqSettings) -> _QpSet:
        return _QpSet(R, N, n_obs, [_RobotQp(N, n_obs, R, settings) for _ in range(R)])

    @property
    def calls(self) -> int:
        return sum(r.calls for r in self.robots)

    @property
    def admm_iterations(self) -> int:
        return sum(r.admm_iterations for r in self.robots)

    def warm_shift(self, steps: int) -> None:
        for r in self.robots:
            r.warm_shift(steps)


# ---------------------------------------------------------------------------------------------------
# The solver
# ---------------------------------------------------------------------------------------------------


class _Game:
    """Precomputed, problem-constant parts of one :func:`solve_ccilq` call."""

    def __init__(self, pb: CcilqProblem, s: CcilqSettings) -> None:
        self.pb = pb
        self.s = s
        R, N = pb.n_robots, pb.horizon
        self.R, self.N, self.n, self.m = R, N, 3 * R, 2 * R
        self.n_obs = len(pb.obstacles)
        self.half_step = 0.5 * pb.dt if pb.midpoint else 0.0  # s: where in a step the heading is taken
        self.pairs = [(i, j) for i in range(R) for j in range(i + 1, R)]
        self.pi = np.array([p[0] for p in self.pairs], dtype=np.int64)
        self.pj = np.array([p[1] for p in self.pairs], dtype=np.int64)
        w_goal, w_smooth, w_ref, w_lead = (float(w) for w in pb.weights)
        self.w = (w_goal, w_smooth, w_ref, w_lead)
        self.z_eps = gaussian_quantile(pb.epsilon)
        self.z_delta = gaussian_quantile(pb.delta)
        # owner[i, j] > 0: robot i carries the separation from j (it yields); default: the larger index
        self.owner = (
            np.tril(np.ones((R, R)), -1) if pb.pair_owner is None else np.asarray(pb.pair_owner, dtype=float)
        )
        # QP order: robots that yield to fewer others first (ties by index)
        self.order = [int(i) for i in np.lexsort((np.arange(R), (self.owner > 0).sum(axis=1)))]
        self.fol = np.asarray(pb.followers, dtype=bool).copy()
        self.fol[pb.leader] = False
        # Constant state Hessians per player (n, n): goal + ref on own position, leader term.
        n = self.n
        Qc = np.zeros((R, n, n))
        for i in range(R):
            a = 3 * i
            Qc[i, a : a + 2, a : a + 2] += 2 * (w_goal + w_ref) * np.eye(2)
            if self.fol[i]:
                b = 3 * pb.leader
                Qc[i, a : a + 2, a : a + 2] += 2 * w_lead * np.eye(2)
                Qc[i, b : b + 2, b : b + 2] += 2 * w_lead * np.eye(2)
                Qc[i, a : a + 2, b : b + 2] -= 2 * w_lead * np.eye(2)
                Qc[i, b : b + 2, a : a + 2] -= 2 * w_lead * np.eye(2)
            Qc[i, a + 2, a + 2] += 1e-9  # keeps the heading block non-singular
        self.Qc = Qc
        # Control cost: C2 = w_smooth dt^2 (v^2 + omega^2) on the player's own inputs.
        self.rho_u = 2 * w_smooth
        Rm = np.zeros((R, N, 2 * R, 2 * R))
        for i in range(R):
            Rm[i, :, 2 * i : 2 * i + 2, 2 * i : 2 * i + 2] = self.rho_u * np.eye(2)
        self.Rm = Rm
        Wj = np.zeros((n, n))
        for i in range(R):
            Wj[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] = pb.noise[i]
        self.W = Wj
        self.driver = s.covariance_model == "driver"
        self.limits = VelocityLimits(pb.v_max, pb.omega_max, pb.v_min)
        self.lim_lo = np.array([pb.v_min, -pb.omega_max])
        self.lim_hi = np.array([pb.v_max, pb.omega_max])
        self.scale = np.array([pb.v_max, pb.omega_max])
        # the game clamps its steps a little inside the limits (non-degenerate rows for the QP)
        span = self.lim_hi - self.lim_lo
        self.game_lo = self.lim_lo + s.input_backoff * span
        self.game_hi = self.lim_hi - s.input_backoff * span

    # -- dynamics -------------------------------------------------------------------------------
    def rollout_batch(
        self,
        x0: FloatArray,
        ubar: FloatArray,
        xbar: FloatArray,
        du: FloatArray,
        dx: FloatArray,
        K: FloatArray,
        alphas: FloatArray,
    ) -> tuple[FloatArray, FloatArray]:
        """Nonlinear rollouts for step lengths ``alphas`` (B,): states (B, R, N+1, 3), inputs (B, R, N, 2)."""
        Bn = len(alphas)
        R, N, dt = self.R, self.N, self.pb.dt
        X = np.empty((Bn, R, N + 1, 3))
        U = np.empty((Bn, R, N, 2))
        X[:, :, 0] = x0
        a3 = alphas[:, None, None]
        for k in range(N):
            dev = X[:, :, k] - xbar[None, :, k]
            if k > 0:
                dev -= a3 * dx[None, :, k]
            u = ubar[None, :, k] + a3 * du[None, :, k] - (dev.reshape(Bn, 3 * R) @ K[k].T).reshape(Bn, R, 2)
            np.minimum(np.maximum(u, self.lim_lo, out=u), self.lim_hi, out=u)
            U[:, :, k] = u
            th = X[:, :, k, 2]
            psi = th + self.half_step * u[..., 1]
            X[:, :, k + 1, 0] = X[:, :, k, 0] + dt * u[..., 0] * np.cos(psi)
            X[:, :, k + 1, 1] = X[:, :, k, 1] + dt * u[..., 0] * np.sin(psi)
            X[:, :, k + 1, 2] = th + dt * u[..., 1]
        return X, U

    def linearise(self, xbar: FloatArray, ubar: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Joint Jacobians ``A`` (N, n, n) and ``B`` (N, n, m) of the unicycles around the nominal
        (Euler, or midpoint: the heading ``psi = phi + h omega`` with ``h = dt / 2`` also makes the
        position depend on ``omega``)."""
        R, N, dt, h = self.R, self.N, self.pb.dt, self.half_step
        v = ubar[:, :, 0].T  # (N, R)
        psi = xbar[:, :N, 2].T + h * ubar[:, :, 1].T
        s, c = np.sin(psi), np.cos(psi)
        ent = np.stack([-dt * v * s, dt * v * c, dt * c, dt * s], axis=-1)  # (N, R, 4)
        A = np.broadcast_to(np.eye(self.n), (N, self.n, self.n)).copy()
        B = np.zeros((N, self.n, self.m))
        for i in range(R):
            a, b = 3 * i, 2 * i
            A[:, a, a + 2] = ent[:, i, 0]
            A[:, a + 1, a + 2] = ent[:, i, 1]
            B[:, a, b] = ent[:, i, 2]
            B[:, a + 1, b] = ent[:, i, 3]
            B[:, a, b + 1] = h * ent[:, i, 0]
            B[:, a + 1, b + 1] = h * ent[:, i, 1]
            B[:, a + 2, b + 1] = dt
        return A, B

    # -- constraints ----------------------------------------------------------------------------
    def geometry(self, X: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """For positions of states (..., R, N+1, 3) at steps 1..N: obstacle sd (..., R, O, N) and normals
        (..., R, O, N, 2); pair distances (..., P, N) and unit directions (..., P, N, 2)."""
        P = X[..., 1:, :2]  # (..., R, N, 2)
        lead = P.shape[:-1]
        flat = P.reshape(-1, 2)
        n_obs = self.n_obs
        sd = np.empty((*lead[:-2], self.R, n_obs, self.N))
        nr = np.empty((*lead[:-2], self.R, n_obs, self.N, 2))
        vel = self.pb.obstacle_velocities
        steps = self.pb.dt * np.arange(1, self.N + 1)  # (N,) time of steps 1..N
        for o, poly in enumerate(self.pb.obstacles):
            if vel is not None and np.any(vel[o] != 0.0):  # in the moving obstacle's own frame
                d, gr = polygon_distance((P - steps[:, None] * vel[o]).reshape(-1, 2), poly)
            else:
                d, gr = polygon_distance(flat, poly)
            sd[..., o, :] = d.reshape(lead)
            nr[..., o, :, :] = gr.reshape(*lead, 2)
        rel = P[..., self.pi, :, :] - P[..., self.pj, :, :]  # (..., P, N, 2)
        dist = np.linalg.norm(rel, axis=-1)
        with np.errstate(invalid="ignore", divide="ignore"):
            eta = np.where(dist[..., None] > 1e-9, rel / dist[..., None], np.array([1.0, 0.0]))
        return sd, nr, dist, eta

    def sigmas(self, mom: _Moments, nr: FloatArray, eta: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Chance back-offs ``backoff_scale (z sqrt(a^T Sigma a) + max(0, -a^T mu)) + residual_tolerance``:
        obstacles (R, O, N), pairs (P, N) (with leading dimensions of ``nr`` and ``eta``, if any)."""
        R, N = self.R, self.N
        cov, mean = mom
        C = cov[1:]  # (N, n, n) at steps 1..N
        idx = 3 * np.arange(R)
        Spp = np.stack(
            [C[:, idx + a][:, :, idx + b] for a in (0, 1) for b in (0, 1)], axis=-1
        )  # (N, R, R, 4)
        Spp = Spp.reshape(N, R, R, 2, 2)
        own = np.transpose(Spp[:, np.arange(R), np.arange(R)], (1, 0, 2, 3))  # (R, N, 2, 2)
        s_obs = chance_tightening(nr, own[:, None], self.pb.epsilon) if self.n_obs else np.zeros((R, 0, N))
        if self.pairs:
            pi, pj = self.pi, self.pj
            Srr = Spp[:, pi, pi] + Spp[:, pj, pj] - Spp[:, pi, pj] - Spp[:, pj, pi]  # (N, P, 2, 2)
            s_pair = chance_tightening(eta, np.transpose(Srr, (1, 0, 2, 3)), self.pb.delta)
        else:
            s_pair = np.zeros((0, N))
        if mean is not None:  # the expected tracking error, where it takes the robot towards a constraint
            mp = mean[:, 1:, :2]  # (R, N, 2)
            if self.n_obs:
                s_obs = s_obs + np.maximum(-np.sum(nr * mp[:, None], axis=-1), 0.0)
            if self.pairs:
                s_pair = s_pair + np.maximum(-np.sum(eta * (mp[self.pi] - mp[self.pj]), axis=-1), 0.0)
        # the solver's residual tolerance is added, so that a converged solve (residual at most the
        # tolerance) satisfies the chance constraints themselves, not just up to the tolerance (with
        # the driver model's back-offs of a few mm, a 1 mm shortfall would double the violation rate)
        f = self.pb.backoff_scale
        tol = self.s.residual_tolerance
        return np.asarray(f * s_obs + tol), np.asarray(f * s_pair + tol)

    def thresholds(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        pb = self.pb
        c_pair = pb.pair_distance[self.pi, self.pj] if self.pairs else np.zeros((0, self.N))
        s_pair = pb.pair_soft[self.pi, self.pj] if self.pairs else np.zeros((0, self.N))
        return pb.obstacle_clearance, pb.obstacle_soft, c_pair, s_pair

    # -- costs ----------------------------------------------------------------------------------
    def player_costs(
        self, X: FloatArray, U: FloatArray, al: _AlState, covs: list[_Moments]
    ) -> tuple[FloatArray, FloatArray]:
        """Each player's total cost and the group violations for trajectories (B, R, N+1, 3), (B, R, N, 2).

        Returns ``J`` (B, R) with the Lagrangian and soft terms, and ``viol`` (B,): the sum over
        constraint groups of their largest violation (m). The chance back-offs are those of each
        trajectory's own constraint directions (the largest over the covariances ``covs``), so the
        merit is a function of the trajectory alone.
        """
        pb = self.pb
        w_goal, _, w_ref, w_lead = self.w
        P = X[..., 1:, :2]
        J = w_goal * np.sum((P - pb.goal_targets) ** 2, axis=(-1, -2))
        J += w_ref * np.sum((P - pb.reference) ** 2, axis=(-1, -2))
        if np.any(self.fol):
            e = P - P[..., pb.leader : pb.leader + 1, :, :] - pb.offsets[:, None, :]
            J += self.fol * w_lead * np.sum(e**2, axis=(-1, -2))
        J += 0.5 * self.rho_u * np.sum(U**2, axis=(-1, -2))
        geo = self.geometry(X)
        sd, dist = geo[0], geo[2]
        back = _backoffs(self, covs, geo)
        off = self.s.interior_offset
        h_obs, h_pair, hs_obs, hs_pair = self.residuals(sd, dist, back, off)
        mu = al.mu
        if self.n_obs:
            J += np.sum(_al_value(h_obs, al.lam_obs, mu), axis=(-1, -2))
            J += pb.soft_weight * np.sum(np.maximum(hs_obs, 0.0) ** 2, axis=(-1, -2))
        viol = np.zeros(X.shape[0])
        if self.n_obs:
            viol += np.sum(np.maximum(h_obs - off, 0.0).max(axis=-1), axis=(-1, -2))
        if self.pairs:
            a_pair = _al_value(h_pair, al.lam_pair, mu) + pb.soft_weight * np.maximum(hs_pair, 0.0) ** 2
            tot = a_pair.sum(axis=-1)  # (B, P)
            J += tot @ self._owner_matrix()  # (B, R)
            viol += np.sum(np.maximum(h_pair - off, 0.0).max(axis=-1), axis=-1)
        return J, viol

    def _owner_matrix(self) -> FloatArray:
        """(P, R): weight of pair p in player r's cost."""
        W = np.zeros((len(self.pairs), self.R))
        W[np.arange(len(self.pairs)), self.pi] = self.owner[self.pi, self.pj]
        W[np.arange(len(self.pairs)), self.pj] = self.owner[self.pj, self.pi]
        return W

    def residuals(
        self, sd: FloatArray, dist: FloatArray, back: tuple[FloatArray, FloatArray], offset: float = 0.0
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Residuals ``c + z sigma + offset - g`` (positive when violated), hard and soft, obstacles and
        pairs.

        The game's Lagrangian terms use ``offset = interior_offset``: its steps then keep a hair inside
        the constraints that the QP enforces, so that the QP has nothing to correct (and no degenerate
        active rows) once the multipliers are right.
        """
        c_obs, cs_obs, c_pair, cs_pair = self.thresholds()
        b_obs, b_pair = back
        h_obs = c_obs + b_obs + offset - sd
        hs_obs = cs_obs + b_obs - sd
        h_pair = c_pair + b_pair + offset - dist
        hs_pair = cs_pair + b_pair - dist
        return h_obs, h_pair, hs_obs, hs_pair

    def quadratise(
        self,
        X: FloatArray,
        U: FloatArray,
        al: _AlState,
        geo: tuple[FloatArray, ...],
        back: tuple[FloatArray, FloatArray],
        damping: float = 0.0,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Gauss–Newton ``Q`` (M, N+1, n, n), ``q`` (M, N+1, n), ``R`` (M, N, m, m), ``r`` (M, N, m) at
        (X, U).

        ``damping`` adds the Levenberg–Marquardt term ``damping ||dx_i||^2 / 2`` on each player's own
        state update (it makes up for the curvature Gauss–Newton leaves out, mostly the heading's).
        """
        pb = self.pb
        R, N, n = self.R, self.N, self.n
        w_goal, _, w_ref, w_lead = self.w
        sd, nr, dist, eta = geo
        P = X[:, 1:, :2]  # (R, N, 2)
        Q = np.zeros((R, N + 1, n, n))
        Q[:, 1:] = self.Qc[:, None]
        if damping > 0:
            for i in range(R):
                Q[i, 1:, 3 * i : 3 * i + 3, 3 * i : 3 * i + 3] += damping * np.eye(3)
        q = np.zeros((R, N + 1, n))
        grad_own = 2 * w_goal * (P - pb.goal_targets) + 2 * w_ref * (P - pb.reference)  # (R, N, 2)
        if np.any(self.fol):
            e = P - P[pb.leader][None] - pb.offsets[:, None, :]
            grad_own += 2 * w_lead * self.fol[:, None, None] * e
            b = 3 * pb.leader
            q[:, 1:, b : b + 2] -= 2 * w_lead * self.fol[:, None, None] * e
        for i in range(R):
            q[i, 1:, 3 * i : 3 * i + 2] += grad_own[i]
        h_obs, h_pair, hs_obs, hs_pair = self.residuals(sd, dist, back, self.s.interior_offset)
        mu = al.mu
        ws = pb.soft_weight
        if self.n_obs:
            # d(h)/dp = -n. AL: coefficient max(0, lam + mu h); soft: 2 ws max(0, hs).
            act = al.lam_obs + mu * h_obs > 0
            gco = np.maximum(al.lam_obs + mu * h_obs, 0.0) + 2 * ws * np.maximum(hs_obs, 0.0)  # (R, O, N)
            hco = mu * act + 2 * ws * (hs_obs > 0)
            gsum = -np.einsum("ron,rond->rnd", gco, nr)  # (R, N, 2)
            hsum = np.einsum("ron,rond,rone->rnde", hco, nr, nr)  # (R, N, 2, 2)
            for i in range(R):
                a = 3 * i
                q[i, 1:, a : a + 2] += gsum[i]
                Q[i, 1:, a : a + 2, a : a + 2] += hsum[i]
        if self.pairs:
            act = al.lam_pair + mu * h_pair > 0
            gco = np.maximum(al.lam_pair + mu * h_pair, 0.0) + 2 * ws * np.maximum(hs_pair, 0.0)  # (P, N)
            hco = mu * act + 2 * ws * (hs_pair > 0)
            gv = gco[..., None] * eta  # (P, N, 2): d/dp_i of the term is -gv, d/dp_j is +gv
            hm = hco[..., None, None] * eta[..., :, None] * eta[..., None, :]  # (P, N, 2, 2)
            for p, (i, j) in enumerate(self.pairs):
                a, b = 3 * i, 3 * j
                for pl, wgt in ((i, self.owner[i, j]), (j, self.owner[j, i])):
                    if wgt == 0:
                        continue
                    q[pl, 1:, a : a + 2] -= wgt * gv[p]
                    q[pl, 1:, b : b + 2] += wgt * gv[p]
                    Q[pl, 1:, a : a + 2, a : a + 2] += wgt * hm[p]
                    Q[pl, 1:, b : b + 2, b : b + 2] += wgt * hm[p]
                    Q[pl, 1:, a : a + 2, b : b + 2] -= wgt * hm[p]
                    Q[pl, 1:, b : b + 2, a : a + 2] -= wgt * hm[p]
        r = np.zeros((R, N, self.m))
        for i in range(R):
            r[i, :, 2 * i : 2 * i + 2] = self.rho_u * U[i]
        return Q, q, self.Rm, r


@dataclass
class _AlState:
    lam_obs: FloatArray  # (R, O, N)
    lam_pair: FloatArray  # (P, N)
    mu: float


def _al_value(h: FloatArray, lam: FloatArray, mu: float) -> FloatArray:
    """Augmented-Lagrangian term ``(max(0, lam + mu h)^2 - lam^2) / (2 mu)`` elementwise."""
    return np.asarray((np.maximum(lam + mu * h, 0.0) ** 2 - lam**2) / (2.0 * mu))


def _linear_rollout(
    A: FloatArray, B: FloatArray, K: FloatArray, g: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """``dx_{k+1} = A dx + B du``, ``du = -K dx + g``, ``dx_0 = 0``: dx (N+1, n), du (N, m)."""
    N, n, _ = A.shape
    dx = np.zeros((N + 1, n))
    du = np.empty((N, B.shape[2]))
    for k in range(N):
        du[k] = g[k] - K[k] @ dx[k]
        dx[k + 1] = A[k] @ dx[k] + B[k] @ du[k]
    return dx, du


def solve_ccilq(
    problem: CcilqProblem,
    settings: CcilqSettings | None = None,
    warm_start: CcilqWarmStart | None = None,
    deadline: float | None = None,
    trace: list[dict[str, float]] | None = None,
) -> CcilqResult:
    """Solve the chance-constrained LQ game ``problem`` (seed Algorithm 1).

    Parameters
    ----------
    problem : CcilqProblem
    settings : CcilqSettings, optional
        Tolerances, augmented-Lagrangian schedule, trust region, line search, OSQP settings.
    warm_start : CcilqWarmStart, optional
        Multipliers, penalty, gains and QP workspace of the previous replan (already shifted). Without
        it the solve is *cold*: ``max_iterations`` and ``cold_time_limit`` apply, else
        ``warm_iterations`` and ``time_limit``.
    deadline : float, optional
        ``time.perf_counter()`` value by which the solver returns (default: now + the time limit).
    trace : list, optional
        When given, one dict of figures per inner iteration is appended (merit, step length, damping,
        trust region, OSQP calls, residual): for diagnostics and tests.

    Returns
    -------
    CcilqResult
        ``status`` is ``CONVERGED`` only when the inner step is below ``step_tolerance`` (or the merit
        stalls) and every tightened chance-constraint residual is at most ``residual_tolerance``.

    Raises
    ------
    ProblemDefinitionError
        When the problem's arrays have wrong shapes or values.
    """
    t_start = time.perf_counter()
    problem.check()
    s = settings or CcilqSettings()
    g = _Game(problem, s)
    R, N, n_obs, n = g.R, g.N, g.n_obs, g.n
    Pn = len(g.pairs)
    cold = warm_start is None
    max_iter = s.max_iterations if cold else s.warm_iterations
    if deadline is None:
        deadline = t_start + (s.cold_time_limit if cold else s.time_limit)
    stats: dict[str, float] = {
        "qp_ms": 0.0,
        "game_ms": 0.0,
        "qp_failures": 0.0,
        "line_search_rejects": 0.0,
        "slack": 0.0,
        "moments_ms": 0.0,
    }
    # -- initial nominal, multipliers, covariances ----------------------------------------------
    u = np.clip(np.asarray(problem.initial_inputs, dtype=float), g.lim_lo, g.lim_hi)
    x0 = np.asarray(problem.x0, dtype=float)
    zero_dx = np.zeros((R, N + 1, 3))
    zero_du = np.zeros((R, N, 2))
    zeroK = np.zeros((N, 2 * R, n))
    X, _ = g.rollout_batch(x0, u, np.zeros((R, N + 1, 3)), zero_du, zero_dx, zeroK, np.zeros(1))
    x = X[0]
    if (
        warm_start is not None
        and warm_start.obstacle_multipliers.shape == (R, n_obs, N)
        and warm_start.gains.shape == (N, 2 * R, n)
    ):
        al = _AlState(
            warm_start.obstacle_multipliers.copy(),
            warm_start.pair_multipliers[g.pi, g.pj].copy() if Pn else np.zeros((0, N)),
            float(warm_start.penalty),
        )
        K = warm_start.gains.copy()
        qp = (
            warm_start.qp
            if (
                warm_start.qp is not None
                and (warm_start.qp.R, warm_start.qp.N, warm_start.qp.n_obs) == (R, N, n_obs)
            )
            else None
        )
    else:
        al = _AlState(np.zeros((R, n_obs, N)), np.zeros((Pn, N)), s.al_penalty)
        K = None
        qp = None
    if qp is None:
        qp = _QpSet.make(R, N, n_obs, s)
    calls0, admm0 = qp.calls, qp.admm_iterations
    if K is None and not g.driver:  # the game's covariances need gains: one unconstrained game solve
        A, B = g.linearise(x, u)
        geo0 = g.geometry(x)
        back0 = (np.zeros((R, n_obs, N)), np.zeros((Pn, N)))
        Qm, qv, Rm, rv = g.quadratise(x, u, _AlState(al.lam_obs * 0, al.lam_pair * 0, al.mu), geo0, back0)
        try:
            K = solve_lq_game(A, B, Qm, qv, Rm, rv, [2] * R).K
        except np.linalg.LinAlgError:
            K = zeroK.copy()
    mom0 = warm_start.moments if warm_start is not None else None
    if (
        g.driver
        and K is not None  # (the warm start fits the problem)
        and mom0 is not None
        and mom0[0].shape == (N + 1, n, n)
        and mom0[1] is not None
        and mom0[1].shape == (R, N + 1, 3)
    ):
        cov = mom0  # the previous plan's moments, shifted: recomputed for this nominal before judging
        cov_of: FloatArray | None = None
        t_mom = warm_start.moments_s if warm_start is not None else 0.0
    else:
        t_m = time.perf_counter()
        cov = _closed_loop_covariance(g, x, u, K if K is not None else zeroK)
        t_mom = time.perf_counter() - t_m
        stats["moments_ms"] += t_mom * 1e3
        cov_of = x  # the nominal whose moments ``cov`` are (the driver model's depend on it alone)
    # t_mom: time kept back from the deadline for the moments of the final nominal (the driver
    # model's cost a few ms; the game model's are cheap and were always computed past it)
    if not g.driver:
        t_mom = 0.0
    cov_hist = [cov]
    geo = g.geometry(x)
    back = g.sigmas(cov, geo[1], geo[3])
    J, viol = g.player_costs(x[None], u[None], al, cov_hist)
    merit = float(J.sum() + s.violation_weight * viol[0])
    iters = 0
    outer = 1
    converged_at: float | None = None
    status = CcilqStatus.ITERATION_LIMIT
    message = ""
    prev_res = math.inf
    inner_done = False
    alphas = np.asarray(s.line_search, dtype=float)
    # expected time of an iteration: the previous solve's mean for the first one (a solve that made no
    # iteration passes 0, so the next one makes one), then the last one's. Half the mean, as before,
    # started iterations that ran past the deadline: warm replan p95 61 ms against 49 ms on diamond_3
    # (one core busy), with more reactive replans and no better plans elsewhere.
    t_iter = warm_start.iteration_s if warm_start is not None else 0.0
    t_iter_max = 0.0
    lqsol: LqGameSolution | None = None
    damping = s.damping
    trust = 1.0  # scale of the trust region (heading_trust, position_trust)
    while True:
        now = time.perf_counter()
        if iters >= max_iter:
            status = CcilqStatus.ITERATION_LIMIT
            message = f"iteration cap {max_iter} reached"
            break
        if now + max(t_iter, 1e-3) + t_mom > deadline:
            status = CcilqStatus.TIME_LIMIT
            message = f"deadline reached after {iters} iterations"
            break
        t_it0 = now
        iters += 1
        # 1-2. linearise and quadratise around the nominal
        A, B = g.linearise(x, u)
        Qm, qv, Rm, rv = g.quadratise(x, u, al, geo, back, damping)
        # 3. the feedback-Nash LQ game
        t_g = time.perf_counter()
        try:
            ut = u.transpose(1, 0, 2).reshape(N, 2 * R)
            lqsol = solve_lq_game(
                A,
                B,
                Qm,
                qv,
                Rm,
                rv,
                [2] * R,
                du_lo=np.tile(g.game_lo, R) - ut,
                du_hi=np.tile(g.game_hi, R) - ut,
            )
        except np.linalg.LinAlgError:
            status = CcilqStatus.FAILED if iters == 1 else CcilqStatus.ITERATION_LIMIT
            message = "singular stage system in the LQ game"
            break
        stats["game_ms"] += (time.perf_counter() - t_g) * 1e3
        # 4. the game's proposed update, open loop on the linear model
        dxs, _ = _linear_rollout(A, B, lqsol.K, lqsol.g)
        dx_star = dxs.reshape(N + 1, R, 3).transpose(1, 0, 2)
        # 5. OSQP: the game's step made feasible for the linearised hard constraints, robot by robot
        t_q = time.perf_counter()
        step_res = _solve_step_qps(g, qp, x, u, A, B, lqsol, dx_star, geo, back, deadline, trust)
        stats["qp_ms"] += (time.perf_counter() - t_q) * 1e3
        qp_solved = step_res.solved
        if not qp_solved:
            stats["qp_failures"] += 1
        dx_step, du_step = step_res.dx, step_res.du
        stats["slack"] = max(stats["slack"], step_res.slack)
        # 6. line search (one batched nonlinear rollout with the game's feedback)
        Xb, Ub = g.rollout_batch(x0, u, x, du_step, dx_step, lqsol.K, alphas)
        Jb, vb = g.player_costs(Xb, Ub, al, cov_hist)
        mb = Jb.sum(axis=1) + s.violation_weight * vb
        best = int(np.argmin(mb))
        step = 0.0
        accepted = bool(mb[best] < merit - 1e-12 * max(1.0, abs(merit)))
        # Levenberg–Marquardt schedule: a full step lowers the damping, a short or no step raises it
        if accepted and best == 0:
            damping = max(damping / s.damping_factor, s.damping_min)
            trust = min(trust * 2.0, 1.0)
        elif qp_solved and (not accepted or alphas[best] < 0.5):  # the model, not the QP, fell short
            damping = min(damping * s.damping_factor, s.damping_max)
            trust = max(trust * 0.5, s.trust_min)
        if accepted:
            step = float(np.max(np.abs(Ub[best] - u) / g.scale))
            rel = (merit - float(mb[best])) / max(abs(merit), 1e-9)
            x, u = Xb[best], Ub[best]
            K = lqsol.K
            geo = g.geometry(x)
            # the game model: the new policy's covariances join the set whose largest back-offs the
            # constraints use (so the back-offs only grow: the merit stays comparable and the loops
            # terminate). The driver model: the moments of the new nominal (they follow its speeds
            # and turns; a few ms). Holding them through the inner loop, as an earlier version did,
            # left the loop converged on stale back-offs, and the residual check after it started a
            # second inner loop: 11-15 iterations instead of 5-8 on diamond_1..3, cold.
            t_m = time.perf_counter()
            cov = _closed_loop_covariance(g, x, u, K)
            stats["moments_ms"] += (time.perf_counter() - t_m) * 1e3
            if g.driver:  # the reserve for the final moments: this solve's own measurement
                t_mom = time.perf_counter() - t_m
            cov_of = x
            cov_hist = [cov] if g.driver else [*cov_hist, cov]
            back = _backoffs(g, cov_hist, geo)
            J, viol = g.player_costs(x[None], u[None], al, cov_hist)
            merit = float(J.sum() + s.violation_weight * viol[0])
            inner_done = qp_solved and (step <= s.step_tolerance or rel <= s.cost_tolerance)
        else:
            stats["line_search_rejects"] += 1
            inner_done = qp_solved  # no descent along a solved QP's step: stationary
        t_iter = time.perf_counter() - t_it0
        t_iter_max = max(t_iter_max, t_iter)
        if trace is not None:
            trace.append(
                {
                    "merit": merit,
                    "alpha": float(alphas[best]) if accepted else 0.0,
                    "step": step,
                    "damping": damping,
                    "trust": trust,
                    "osqp_calls": float(step_res.osqp_calls),
                    "qp_solved": float(qp_solved),
                    "residual": _max_residual(g, x, geo, back),
                    "lam_max": float(max(al.lam_obs.max(initial=0.0), al.lam_pair.max(initial=0.0))),
                    "ms": t_iter * 1e3,
                }
            )
        if not inner_done:
            continue
        # -- outer loop: covariances of the current policy, residuals, multiplier / penalty update --
        res_before = _max_residual(g, x, geo, back)
        # back-offs never shrink within a solve (so the outer loop terminates); they are at least those
        # of the current policy's own closed-loop covariances, so its chance constraints hold
        if not (g.driver and cov_of is x):  # (else: the same nominal, the same covariances)
            t_m = time.perf_counter()
            cov = _closed_loop_covariance(g, x, u, K if K is not None else zeroK)
            t_mom = (time.perf_counter() - t_m) if g.driver else 0.0
            stats["moments_ms"] += (time.perf_counter() - t_m) * 1e3
            cov_of = x
        # the game model's back-offs are the envelope of its recent policies'; the driver model's are
        # those of the current nominal alone (its moments follow the plan, not a policy; the envelope of
        # earlier, rougher nominals' would tighten the plan for errors it no longer makes)
        cov_hist = [cov] if g.driver else [*cov_hist, cov]
        back = _backoffs(g, cov_hist, geo)
        res = _max_residual(g, x, geo, back)
        if trace is not None:
            trace.append({"outer": float(outer), "res_before": res_before, "res_after": res, "mu": al.mu})
        if res <= s.residual_tolerance:
            status = CcilqStatus.CONVERGED
            converged_at = time.perf_counter() - t_start
            message = f"converged: {iters} iterations, {outer} outer, residual {res:.2e} m"
            break
        if outer >= s.max_outer:
            status = CcilqStatus.ITERATION_LIMIT
            message = f"outer-iteration cap {s.max_outer} reached with residual {res:.2e} m"
            break
        h_obs, h_pair, _, _ = g.residuals(geo[0], geo[2], back, s.interior_offset)
        al.lam_obs = np.maximum(0.0, al.lam_obs + al.mu * h_obs)
        al.lam_pair = np.maximum(0.0, al.lam_pair + al.mu * h_pair)
        if res > s.al_decrease * prev_res:
            al.mu = min(al.mu * s.al_growth, s.al_penalty_max)
        prev_res = res
        outer += 1
        J, viol = g.player_costs(x[None], u[None], al, cov_hist)
        merit = float(J.sum() + s.violation_weight * viol[0])
        inner_done = False
    Kf = K if K is not None else zeroK
    if status is not CcilqStatus.CONVERGED:
        if not (g.driver and cov_of is x):
            t_m = time.perf_counter()
            cov = _closed_loop_covariance(g, x, u, Kf)  # the returned policy's own covariances
            t_mom = (time.perf_counter() - t_m) if g.driver else 0.0
            stats["moments_ms"] += (time.perf_counter() - t_m) * 1e3
        cov_hist = [cov] if g.driver else [*cov_hist, cov]
        back = _backoffs(g, cov_hist, geo)
    res = _max_residual(g, x, geo, back)
    ff = u.reshape(R, N, 2).transpose(1, 0, 2).reshape(N, 2 * R) + np.einsum(
        "kmn,kn->km", Kf, x[:, :N].transpose(1, 0, 2).reshape(N, n)
    )
    lam_pair_full = np.zeros((R, R, N))
    if Pn:
        lam_pair_full[g.pi, g.pj] = al.lam_pair
        lam_pair_full[g.pj, g.pi] = al.lam_pair
    stats["moments_last_ms"] = t_mom * 1e3
    stats["iteration_ms"] = (time.perf_counter() - t_start) * 1e3 / max(iters, 1)
    stats["iteration_max_ms"] = t_iter_max * 1e3
    stats["qp_calls"] = float(qp.calls - calls0)
    stats["admm_iterations"] = float(qp.admm_iterations - admm0)
    return CcilqResult(
        status=status,
        states=x,
        inputs=u,
        gains=Kf,
        feedforward=ff,
        covariances=cov[0],
        tracking_mean=cov[1],
        iterations=iters,
        outer_iterations=outer,
        max_residual=float(res),
        converge_s=converged_at,
        solve_s=time.perf_counter() - t_start,
        message=message or status.value,
        obstacle_multipliers=al.lam_obs,
        pair_multipliers=lam_pair_full,
        penalty=al.mu,
        stats=stats,
        qp=qp,
    )


#: Moments of the recent policies whose largest back-offs the constraints use (a bounded memory of
#: the monotone envelope: the cost of an evaluation stays fixed while the back-offs settle).
_COV_MEMORY = 4


def _closed_loop_covariance(g: _Game, x: FloatArray, u: FloatArray, K: FloatArray) -> _Moments:
    """Moments of the nominal ``(x, u)`` (R, N+1, 3), (R, N, 2) as executed.

    ``covariance_model`` ``driver``: each robot's driver tracking its own plan
    (:func:`~formation_planner.tracking_covariance.tracking_moments`: mean and covariance; the robots'
    errors are independent, so the joint covariance is block-diagonal and ``K`` is not used);
    ``game``: the linearisation at ``(x, u)`` under the game's feedback ``K`` (zero mean).
    """
    if g.driver:
        s = g.s
        mom = tracking_moments(x, u, g.pb.dt, g.pb.noise, s.tracking, g.limits, 1.0 / s.driver_rate_hz)
        out = np.zeros((g.N + 1, g.n, g.n))
        for i in range(g.R):
            out[:, 3 * i : 3 * i + 3, 3 * i : 3 * i + 3] = mom.cov[i]
        return out, mom.mean
    A, B = g.linearise(x, u)
    return propagate_covariance(A - B @ K, g.W), None


def _backoffs(g: _Game, covs: list[_Moments], geo: tuple[FloatArray, ...]) -> tuple[FloatArray, FloatArray]:
    """Chance back-offs along the current constraint directions: the largest over the last
    ``_COV_MEMORY`` covariances of ``covs`` (the latest one, the current policy's, always included)."""
    recent = covs[-_COV_MEMORY:]
    bo, bp = g.sigmas(recent[0], geo[1], geo[3])
    for c in recent[1:]:
        b2 = g.sigmas(c, geo[1], geo[3])
        bo, bp = np.maximum(bo, b2[0]), np.maximum(bp, b2[1])
    return bo, bp


def _max_residual(
    g: _Game, x: FloatArray, geo: tuple[FloatArray, ...], back: tuple[FloatArray, FloatArray]
) -> float:
    """Largest hard residual (chance constraints and arena) of the nominal, m (0 when all hold)."""
    h_obs, h_pair, _, _ = g.residuals(geo[0], geo[2], back)
    res = 0.0
    if h_obs.size:
        res = max(res, float(h_obs.max()))
    if h_pair.size:
        res = max(res, float(h_pair.max()))
    P = x[:, 1:, :2]
    arena = max(float((g.pb.pos_lo[:, None] - P).max()), float((P - g.pb.pos_hi[:, None]).max()))
    return max(res, arena, 0.0)


@lru_cache(maxsize=16)
def _stiff_table(
    dt: float, v_top: float, v_floor: float, w_heading: float, w_input: float
) -> tuple[FloatArray, FloatArray]:
    """Stationary LQR gains (robot frame) of the unicycle linearisation for a grid of speeds.

    In the frame aligned with the nominal heading the Jacobians depend on the speed only
    (``A = I + dt v e_y e_theta^T``, ``B = dt [e_x, e_theta]``), and the stiff weights are rotation
    invariant, so one table of gains over the speed serves every heading.
    """
    vs = np.linspace(-v_top, v_top, 41)
    vs = vs[np.abs(vs) >= v_floor * 0.999]
    vs = np.unique(np.concatenate([vs, [-v_floor, v_floor]]))
    Qs = np.diag([1.0, 1.0, w_heading])
    Rs = w_input * np.eye(2)
    A = np.broadcast_to(np.eye(3), (len(vs), 3, 3)).copy()
    A[:, 1, 2] = dt * vs
    B = np.broadcast_to(np.array([[dt, 0.0], [0.0, 0.0], [0.0, dt]]), (len(vs), 3, 2))
    At, Bt = np.swapaxes(A, 1, 2), np.swapaxes(B, 1, 2)
    P = np.broadcast_to(Qs, (len(vs), 3, 3)).copy()
    gains = np.zeros((len(vs), 2, 3))
    for _ in range(10000):  # Riccati value iteration to the stationary solution (all speeds at once)
        gains = np.linalg.solve(Rs + Bt @ P @ B, Bt @ P @ A)
        P_new = Qs + At @ P @ (A - B @ gains)
        P_new = 0.5 * (P_new + np.swapaxes(P_new, 1, 2))
        if np.max(np.abs(P_new - P)) <= 1e-10 * max(1.0, float(np.max(np.abs(P)))):
            P = P_new
            break
        P = P_new
    gains = np.linalg.solve(Rs + Bt @ P @ B, Bt @ P @ A)
    return vs, gains


def _stiff_gains(x: FloatArray, u: FloatArray, dt: float, v_top: float, s: CcilqSettings) -> FloatArray:
    """A stiff stabilising feedback (N, R, 2, 3) of each robot's linearisation around ``(x, u)``: the
    change of variables of the QPs (any stabilising gain would do; a stiff one keeps OSQP's iteration
    count low). The stationary LQR gain of the robot-frame model at the nominal speed (floored at
    ``qp_feedback_min_speed``), for the weights ``qp_feedback_weights``, rotated to the world frame."""
    v_floor = s.qp_feedback_min_speed
    w_heading, w_input = s.qp_feedback_weights
    vs, table = _stiff_table(
        round(float(dt), 9), round(float(max(v_top, 2 * v_floor)), 9), v_floor, w_heading, w_input
    )
    v = u[:, :, 0].T  # (N, R)
    v = np.where(np.abs(v) < v_floor, np.where(v < 0, -v_floor, v_floor), v)
    v = np.clip(v, vs[0], vs[-1])
    flat = table.reshape(len(vs), 6)
    Kr = np.stack([np.interp(v, vs, flat[:, j]) for j in range(6)], axis=-1).reshape(*v.shape, 2, 3)
    phi = x[:, :-1, 2].T
    c, s_ = np.cos(phi), np.sin(phi)
    Ks = Kr.copy()  # world frame: K_world[:, :2] = K_robot[:, :2] @ Rot(-phi)
    Ks[..., 0] = Kr[..., 0] * c[..., None] - Kr[..., 1] * s_[..., None]
    Ks[..., 1] = Kr[..., 0] * s_[..., None] + Kr[..., 1] * c[..., None]
    return Ks


@dataclass
class _StepResult:
    dx: FloatArray  # (R, N+1, 3)
    du: FloatArray  # (R, N, 2)
    solved: bool  # every robot's QP solved to tolerance (or needed none)
    slack: float
    osqp_calls: int


def _solve_step_qps(
    g: _Game,
    qps: _QpSet,
    x: FloatArray,
    u: FloatArray,
    A: FloatArray,
    B: FloatArray,
    lq: LqGameSolution,
    dx_game: FloatArray,
    geo: tuple[FloatArray, ...],
    back: tuple[FloatArray, FloatArray],
    deadline: float,
    trust: float,
) -> _StepResult:
    """The inner step's trajectory update: the game's step made feasible, robot by robot in priority order.

    Robot ``i`` (those it yields to first) follows the game's feedback policy given the other robots'
    current updates (the higher-priority robots' final ones, the others' game predictions). When that
    *free* step satisfies every linearised row of its QP, it is the QP's solution (zero regret) and
    OSQP is not called; otherwise OSQP finds the feasible update of least regret
    ``sum_k (du_k + K_i,k dx_k - g_i,k)^T H_i,k (...) / 2``, with ``H_i,k = R_ii + B_i^T Z_i,k+1 B_i`` the
    robot's own stage Hessian: for the other players on their policies this is *exactly* robot ``i``'s
    quadratic cost model minus its Nash value (completion of squares in the Riccati recursion).
    """
    s = g.s
    pb = g.pb
    R, N, n_obs, n = g.R, g.N, g.n_obs, g.n
    sd, nr, dist, eta = geo
    b_obs, b_pair = back
    c_obs, _, c_pair, _ = g.thresholds()
    K = lq.K
    Ab = np.stack([A[:, 3 * i : 3 * i + 3, 3 * i : 3 * i + 3] for i in range(R)], axis=1)  # (N, R, 3, 3)
    Bb = np.stack([B[:, 3 * i : 3 * i + 3, 2 * i : 2 * i + 2] for i in range(R)], axis=1)  # (N, R, 3, 2)
    Ks = _stiff_gains(x, u, pb.dt, max(pb.v_max, -pb.v_min), s)
    dx = dx_game.copy()
    du = np.zeros((R, N, 2))
    out = _StepResult(dx, du, True, 0.0, 0)
    pos = x[:, 1:, :2]
    ut = u.transpose(1, 0, 2)  # (N, R, 2)
    pair_index = {pq: p for p, pq in enumerate(g.pairs)}
    inf = np.inf
    du_game = (
        (lq.g - np.einsum("kmn,kn->km", K, dx_game.transpose(1, 0, 2).reshape(N + 1, n)[:N]))
        .reshape(N, R, 2)
        .transpose(1, 0, 2)
    )
    changed = False  # has a robot already solved deviated from the game's step?
    for i in g.order:
        qp = qps.robots[i]
        a3 = slice(3 * i, 3 * i + 3)
        # -- the free step: the game's policy given the others' current updates
        Ki = K[:, 2 * i : 2 * i + 2, :]  # (N, 2, n)
        Kii = Ki[:, :, a3]
        others = dx.transpose(1, 0, 2).reshape(N + 1, n).copy()
        others[:, a3] = 0.0
        t = lq.g[:, 2 * i : 2 * i + 2] - np.einsum("kan,kn->ka", Ki, others[:N])  # target of du + K_ii dx
        Ai, Bi = Ab[:, i], Bb[:, i]
        if changed:
            dxf = np.zeros((N + 1, 3))
            duf = np.empty((N, 2))
            for k in range(N):
                duf[k] = t[k] - Kii[k] @ dxf[k]
                dxf[k + 1] = Ai[k] @ dxf[k] + Bi[k] @ duf[k]
        else:  # everyone before it took the game's step: its free step is the game's
            dxf = dx_game[i].copy()
            duf = du_game[i].copy()
        Ksi = Ks[:, i]
        D = Kii - Ksi  # (N, 2, 3)
        vf = duf + np.einsum("kab,kb->ka", Ksi, dxf[:N])
        # -- rows (values in the slot order of _RobotQp.__init__) and bounds
        F = Ai - Bi @ Ksi
        Ax_parts = [
            np.ones(qp.nx),
            -F[1:].ravel(),
            -Bi[:, 0, 0],
            -Bi[:, 1, 0],
            -Bi[:, 2, 1],
            np.ones(qp.nu),
            -Ksi[1:].ravel(),
            np.ones(qp.nx + qp.ng),
        ]
        lo_parts = [np.zeros(qp.nx), np.minimum(g.lim_lo - ut[:, i], 0.0).ravel()]
        hi_parts = [np.zeros(qp.nx), np.maximum(g.lim_hi - ut[:, i], 0.0).ravel()]
        lo_x = np.empty((N, 3))
        hi_x = np.empty((N, 3))
        lo_x[:, :2] = np.minimum(np.maximum(pb.pos_lo[i] - pos[i], -trust * s.position_trust), 0.0)
        hi_x[:, :2] = np.maximum(np.minimum(pb.pos_hi[i] - pos[i], trust * s.position_trust), 0.0)
        lo_x[:, 2] = -trust * s.heading_trust
        hi_x[:, 2] = trust * s.heading_trust
        lo_parts += [lo_x.ravel(), np.zeros(qp.ng)]
        hi_parts += [hi_x.ravel(), np.full(qp.ng, inf)]
        if n_obs:
            Ax_parts += [nr[i, :, :, 0].T.ravel(), nr[i, :, :, 1].T.ravel(), np.ones(N * n_obs)]
            lo_parts.append((c_obs[i] + b_obs[i] - sd[i]).T.ravel())
            hi_parts.append(np.full(N * n_obs, inf))
        e_all = np.zeros((N, R - 1, 2))
        rhs_all = np.full((N, R - 1), -1e30)
        for jj, j in enumerate(jx for jx in range(R) if jx != i):
            pidx = pair_index[(min(i, j), max(i, j))]
            e = eta[pidx] if i < j else -eta[pidx]  # (N, 2): unit vector from j to i
            e_all[:, jj] = e
            if g.owner[i, j] > 0:
                rhs_all[:, jj] = c_pair[pidx] + b_pair[pidx] - dist[pidx] + np.sum(e * dx[j, 1:, :2], axis=1)
        Ax_parts += [e_all[..., 0].ravel(), e_all[..., 1].ravel(), np.ones(N * (R - 1))]
        lo_parts.append(rhs_all.ravel())
        hi_parts.append(np.full(N * (R - 1), inf))
        Ax = np.concatenate(Ax_parts)
        lo = np.concatenate(lo_parts)
        hi = np.concatenate(hi_parts)
        z_free = np.concatenate([dxf[1:].ravel(), vf.ravel(), np.zeros(qp.ng)])
        if qp.feasible(Ax, lo, hi, z_free):
            qp.remember(z_free)
            dx[i], du[i] = dxf, duf
            continue
        # -- objective: the regret (v + D dx - t)^T H (v + D dx - t) / 2 in (dx, v), plus the slacks
        Sblk = lq.S[:, 2 * i : 2 * i + 2, 2 * i : 2 * i + 2]
        H = 0.5 * (Sblk + np.swapaxes(Sblk, 1, 2)) + g.rho_u * 1e-3 * np.eye(2)
        DtH = np.swapaxes(D, 1, 2) @ H  # (N, 3, 2)
        DHD = DtH @ D  # (N, 3, 3)
        tri = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]
        reg = 1e-6
        Px_parts = [DHD[1:, a, b] for a, b in tri]
        Px_parts += [DtH[1:, a, b] for a in range(3) for b in range(2)]
        Px_parts += [
            H[:, 0, 0],
            H[:, 0, 1],
            H[:, 1, 1],
            np.full(qp.nx, reg),
            np.full(qp.ng, s.slack_quadratic),
        ]
        Px = np.concatenate(Px_parts)
        Ht = np.einsum("kab,kb->ka", H, t)
        qz = np.zeros(qp.nz)
        qz[: qp.nx - 3] = -np.einsum("kab,kb->ka", DtH[1:], t[1:]).ravel()
        qz[qp.nx : qp.nx + qp.nu] = -Ht.ravel()
        qz[qp.nx + qp.nu :] = s.slack_weight
        z, st = qp.solve(Ax, Px, qz, lo, hi, max(deadline - time.perf_counter(), 1e-4))
        out.osqp_calls += 1
        if z is None:
            out.solved = False
            dx[i], du[i] = dxf, duf  # the rollout's clipping and the line search take it from here
            changed = True
            continue
        out.solved = out.solved and st == "solved"
        changed = True
        dxi = np.zeros((N + 1, 3))
        dxi[1:] = z[: qp.nx].reshape(N, 3)
        vi = z[qp.nx : qp.nx + qp.nu].reshape(N, 2)
        dx[i] = dxi
        du[i] = vi - np.einsum("kab,kb->ka", Ksi, dxi[:N])
        out.slack = max(out.slack, float(np.max(z[qp.nx + qp.nu :], initial=0.0)))
    return out


# ---------------------------------------------------------------------------------------------------
# Monte Carlo validation of the chance constraints
# ---------------------------------------------------------------------------------------------------


def clopper_pearson(k: FloatArray | int, n: int, confidence: float) -> tuple[FloatArray, FloatArray]:
    """One-sided Clopper–Pearson bounds of a binomial rate from ``k`` successes in ``n`` trials.

    Returns ``(lower, upper)``: ``P(p >= lower) >= confidence`` and ``P(p <= upper) >= confidence``
    (each one-sided, exact: the beta quantiles ``B(1 - c; k, n - k + 1)`` and ``B(c; k + 1, n - k)``).
    """
    from scipy.stats import beta

    kk = np.asarray(k, dtype=float)
    lo = np.where(kk > 0, beta.ppf(1.0 - confidence, np.maximum(kk, 1e-12), n - kk + 1), 0.0)
    hi = np.where(kk < n, beta.ppf(confidence, kk + 1, np.maximum(n - kk, 1e-12)), 1.0)
    return np.asarray(lo), np.asarray(hi)


@dataclass(frozen=True, eq=False)
class MonteCarloReport:
    """Empirical violation rates of every chance constraint of a solved game (:func:`monte_carlo`).

    Attributes
    ----------
    n_rollouts : int
    obstacle_rates : ndarray, shape (R, O, N)
        Fraction of rollouts with ``sd(p_i,k) < c_i,o,k`` (steps 1..N).
    pair_rates : ndarray, shape (P, N)
        Fraction with ``||p_i,k - p_j,k|| < d_ij,k`` (pairs ``i < j`` in order).
    obstacle_bounds, pair_bounds : tuple of ndarray
        One-sided Clopper–Pearson ``(lower, upper)`` bounds at ``confidence`` for each rate.
    epsilon, delta : float
        The allowed rates.
    confidence : float
    """

    n_rollouts: int
    obstacle_rates: FloatArray
    pair_rates: FloatArray
    obstacle_bounds: tuple[FloatArray, FloatArray]
    pair_bounds: tuple[FloatArray, FloatArray]
    epsilon: float
    delta: float
    confidence: float

    @property
    def n_constraints(self) -> int:
        return int(self.obstacle_rates.size + self.pair_rates.size)

    @property
    def max_obstacle_rate(self) -> float:
        return float(self.obstacle_rates.max(initial=0.0))

    @property
    def max_pair_rate(self) -> float:
        return float(self.pair_rates.max(initial=0.0))

    def significant_violations(
        self, alpha: float, epsilon: float | None = None, delta: float | None = None
    ) -> int:
        """Constraints whose violation rate exceeds ``epsilon`` (obstacles) or ``delta`` (pairs), default
        the problem's, with family-wise error ``alpha``: the one-sided Clopper–Pearson lower bound at
        ``1 - alpha / n_constraints`` (Bonferroni) lies above the allowed rate. When every constraint
        holds its chance constraint, this is non-zero with probability at most ``alpha``."""
        eps = self.epsilon if epsilon is None else epsilon
        dlt = self.delta if delta is None else delta
        m = max(self.n_constraints, 1)
        n = self.n_rollouts
        lo_o, _ = clopper_pearson(np.round(self.obstacle_rates * n), n, 1.0 - alpha / m)
        lo_p, _ = clopper_pearson(np.round(self.pair_rates * n), n, 1.0 - alpha / m)
        return int(np.sum(lo_o > eps) + np.sum(lo_p > dlt))


def monte_carlo(
    problem: CcilqProblem,
    result: CcilqResult,
    n_rollouts: int,
    rng: np.random.Generator,
    confidence: float = 0.95,
    clip_inputs: bool = False,
) -> MonteCarloReport:
    """Noisy closed-loop rollouts of ``result``'s feedback policy and the violation rate of every chance
    constraint of ``problem``.

    Each rollout runs the problem's unicycle steps with ``x_{k+1} = f(x_k, u_k) + w_k``,
    ``w_k ~ N(0, W)`` (seed eq. 5), under ``u_k = -K_k x_k + g_k`` (eq. 9), from ``problem.x0``.
    ``clip_inputs`` saturates the inputs at the limits (the chance constraints are formulated for the
    unsaturated policy).

    Parameters
    ----------
    problem : CcilqProblem
    result : CcilqResult
        A solve of ``problem``.
    n_rollouts : int
    rng : numpy.random.Generator
    confidence : float
        Of the reported one-sided Clopper–Pearson bounds.
    """
    R, N = problem.n_robots, problem.horizon
    M = int(n_rollouts)
    if M < 1:
        raise ProblemDefinitionError(f"monte_carlo needs n_rollouts >= 1, got {n_rollouts}")
    n = 3 * R
    L = np.linalg.cholesky(problem.noise + 1e-18 * np.eye(3))  # (R, 3, 3)
    X = np.empty((M, R, N + 1, 3))
    X[:, :, 0] = problem.x0
    lo = np.array([problem.v_min, -problem.omega_max])
    hi = np.array([problem.v_max, problem.omega_max])
    dt = problem.dt
    for k in range(N):
        xk = X[:, :, k]
        u = (result.feedforward[k] - xk.reshape(M, n) @ result.gains[k].T).reshape(M, R, 2)
        if clip_inputs:
            u = np.clip(u, lo, hi)
        w = np.einsum("rij,mrj->mri", L, rng.standard_normal((M, R, 3)))
        psi = xk[..., 2] + (0.5 * dt * u[..., 1] if problem.midpoint else 0.0)
        X[:, :, k + 1, 0] = xk[..., 0] + dt * u[..., 0] * np.cos(psi) + w[..., 0]
        X[:, :, k + 1, 1] = xk[..., 1] + dt * u[..., 0] * np.sin(psi) + w[..., 1]
        X[:, :, k + 1, 2] = xk[..., 2] + dt * u[..., 1] + w[..., 2]
    return violation_report(problem, X[:, :, 1:, :2], confidence)


def violation_report(
    problem: CcilqProblem, positions: FloatArray, confidence: float = 0.95
) -> MonteCarloReport:
    """The violation rate of every chance constraint of ``problem`` over sampled positions.

    Parameters
    ----------
    problem : CcilqProblem
        Its ``obstacle_clearance`` (``sd(p_i,k) >= c_i,o,k``) and ``pair_distance``
        (``||p_i,k - p_j,k|| >= d_ij,k``) are the constraints counted, with its ``epsilon``, ``delta``.
    positions : ndarray, shape (M, R, N, 2)
        Robot positions of M rollouts at the steps 1..N, m.
    confidence : float
        Of the reported one-sided Clopper–Pearson bounds.
    """
    P = np.asarray(positions, dtype=float)
    R, N = problem.n_robots, problem.horizon
    if P.ndim != 4 or P.shape[1:] != (R, N, 2) or P.shape[0] < 1:
        raise ProblemDefinitionError(
            f"violation_report: positions must be (M, {R}, {N}, 2) with M >= 1, got {P.shape}"
        )
    M = P.shape[0]
    n_obs = len(problem.obstacles)
    viol_o = np.zeros((R, n_obs, N))
    vel = problem.obstacle_velocities
    steps = problem.dt * np.arange(1, N + 1)
    for o, poly in enumerate(problem.obstacles):
        Q = P if vel is None else P - steps[:, None] * vel[o]  # the obstacle's own frame
        sd, _ = polygon_distance(Q.reshape(-1, 2), poly)
        viol_o[:, o] = np.sum(sd.reshape(M, R, N) < problem.obstacle_clearance[None, :, o], axis=0)
    pairs = [(i, j) for i in range(R) for j in range(i + 1, R)]
    viol_p = np.zeros((len(pairs), N))
    for p, (i, j) in enumerate(pairs):
        d = np.linalg.norm(P[:, i] - P[:, j], axis=-1)  # (M, N)
        viol_p[p] = np.sum(d < problem.pair_distance[i, j][None], axis=0)
    return MonteCarloReport(
        n_rollouts=M,
        obstacle_rates=viol_o / M,
        pair_rates=viol_p / M,
        obstacle_bounds=clopper_pearson(viol_o, M, confidence),
        pair_bounds=clopper_pearson(viol_p, M, confidence),
        epsilon=problem.epsilon,
        delta=problem.delta,
        confidence=confidence,
    )
