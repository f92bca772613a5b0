"""The tracking-error model of plans followed by the driver's law (formation_planner.tracking_covariance),
against independent references: finite differences of the real law and of the real robot motion, a
brute-force Lyapunov recursion written here, Monte Carlo of the linearised system and of the
nonlinear driver law, and Kanayama's equilibrium on a turn."""

from __future__ import annotations

from statistics import NormalDist

import numpy as np
import pytest
from scipy.stats import beta

from formation_planner.dynamics import integrate_exact, rollout
from formation_planner.exceptions import ProblemDefinitionError
from formation_planner.settings import SimSettings
from formation_planner.tracking_covariance import (
    arc_jacobians,
    tracking_covariance,
    tracking_gain,
    tracking_moments,
)
from formation_planner.tracking_montecarlo import rollout_tracking
from jetbot_driver.controller import TrackingGains, VelocityLimits, tracking_command

GAINS = TrackingGains()
LIMITS = VelocityLimits(v_max=0.3, omega_max=2.0, v_min=0.0)
W = np.diag([1e-6, 1e-6, 4e-6])  # per plan step: 1 mm, 2 mrad (the planner's defaults)
DT = 0.1  # s, plan step
TC = 0.05  # s, the driver's control period (20 Hz)
H = 0.01  # s, the simulator's integration step
#: The simulator with the plan's noise: W per plan step in increments per integration step, at rest too.
SIM = SimSettings(
    step=H,
    process_noise=1e-3 / np.sqrt(DT),
    process_noise_heading=2e-3 / np.sqrt(DT),
    process_noise_at_rest=True,
)


def _law_jacobian(ref: np.ndarray, v_ref: float, w_ref: float, eps: float = 1e-7) -> np.ndarray:
    """-d(v, omega)/d(pose) of the real tracking law at the reference, by central differences."""
    J = np.zeros((2, 3))
    for c in range(3):
        d = np.zeros(3)
        d[c] = eps
        up = np.array(tracking_command(ref + d, ref, v_ref, w_ref, GAINS, LIMITS))
        dn = np.array(tracking_command(ref - d, ref, v_ref, w_ref, GAINS, LIMITS))
        J[:, c] = (up - dn) / (2 * eps)
    return -J


def _motion_jacobians(
    x: np.ndarray, u: np.ndarray, tau: float, eps: float = 1e-6
) -> tuple[np.ndarray, np.ndarray]:
    """d(exact unicycle pose after tau)/d(pose, command), by central differences of integrate_exact
    (the command's step is larger: near omega = 0 integrate_exact's arc formula loses the omega^2
    term to rounding below about 1e-5 rad/s)."""

    def f(xx: np.ndarray, uu: np.ndarray) -> np.ndarray:
        return integrate_exact(xx[None], uu[:1], uu[1:], tau)[0]

    A = np.zeros((3, 3))
    B = np.zeros((3, 2))
    for c in range(3):
        d = np.zeros(3)
        d[c] = eps
        A[:, c] = (f(x + d, u) - f(x - d, u)) / (2 * eps)
    for c in range(2):
        d = np.zeros(2)
        d[c] = 1e-3
        B[:, c] = (f(x, u + d) - f(x, u - d)) / 2e-3
    return A, B


@pytest.mark.parametrize(
    ("ref", "v_ref", "w_ref"),
    [
        ((0.3, -0.2, 0.7), 0.25, 0.4),  # Kanayama, turning
        ((1.0, 0.5, -2.5), 0.1, 0.0),  # Kanayama, straight
        ((0.0, 0.0, 1.0), 0.0, 0.8),  # at rest, turning on the spot: heading gain k_alpha only
        ((0.0, 0.0, 1.0), 0.0, 0.0),  # at rest inside the dead bands: no correction at all
    ],
)
def test_gain_is_the_jacobian_of_the_driver_law(ref: tuple[float, ...], v_ref: float, w_ref: float) -> None:
    r = np.array(ref)
    K = tracking_gain(np.array(r[2]), np.array(v_ref), np.array(w_ref), GAINS)
    assert np.allclose(K, _law_jacobian(r, v_ref, w_ref), atol=1e-6)


@pytest.mark.parametrize(("v", "w"), [(0.25, 0.9), (0.3, 0.0), (0.0, -1.5), (0.2, 2e-3)])
def test_arc_jacobians_are_those_of_the_robot_motion(v: float, w: float) -> None:
    x = np.array([0.4, -0.1, 2.2])
    Phi, Gam = arc_jacobians(np.array(x[2]), np.array(v), np.array(w), TC)
    A, B = _motion_jacobians(x, np.array([v, w]), TC)
    assert np.allclose(Phi, A, atol=1e-8) and np.allclose(Gam, B, atol=1e-8)


def _straight_plan(N: int, v: float, theta: float = 0.6) -> tuple[np.ndarray, np.ndarray]:
    U = np.tile([v, 0.0], (1, N, 1))
    return rollout(np.array([[0.2, -0.3, theta]]), U, DT), U


def _brute_force(X: np.ndarray, U: np.ndarray, h: float, tc: float = TC) -> np.ndarray:
    """Covariance of (dx, du_held) by the discrete Lyapunov recursion on the simulator's grid: after
    each integration step of h the noise W h / dt; at each control tick du = -K dx, with K and the
    step's Jacobians by finite differences (so nothing of the module under test is used)."""
    N = U.shape[1]
    per_tick, per_sample = round(tc / h), round(DT / h)
    S = np.zeros((5, 5))
    out = [S[:3, :3].copy()]
    Wh = np.zeros((5, 5))
    Wh[:3, :3] = W * h / DT
    for i in range(N * per_sample):
        k = i // per_sample
        t = i * h
        f = (t - k * DT) / DT
        ref = X[0, k] + f * (X[0, k + 1] - X[0, k])
        if i % per_tick == 0:
            K = _law_jacobian(ref, U[0, k, 0], U[0, k, 1])
            T = np.eye(5)
            T[3:, :3] = -K
            T[3:, 3:] = 0.0
            S = T @ S @ T.T
        A, B = _motion_jacobians(ref, U[0, k], h)
        T = np.zeros((5, 5))
        T[:3, :3], T[:3, 3:], T[3:, 3:] = A, B, np.eye(2)
        S = T @ S @ T.T + Wh
        if (i + 1) % per_sample == 0:
            out.append(S[:3, :3].copy())
    return np.array(out)


def test_straight_reference_matches_a_brute_force_lyapunov_recursion() -> None:
    """Known answer: a straight reference at constant speed (no turning, below the limits). The plan
    is then exactly what the law drives at zero error, so the mean error is zero, and the covariance
    is that of the linear closed loop, here recomputed tick by tick on the 10 ms grid."""
    X, U = _straight_plan(30, 0.2)
    ref = _brute_force(X, U, H)
    mom = tracking_moments(X, U, DT, W, GAINS, LIMITS, TC, noise_step=H)
    assert np.allclose(mom.cov[0], ref, rtol=1e-5, atol=1e-13)
    assert np.max(np.abs(mom.mean)) < 1e-12
    # the default (continuous noise) differs only by where in a period the heading noise enters
    cont = tracking_covariance(X, U, DT, W, GAINS, LIMITS, TC)
    assert np.allclose(cont[0, 1:], ref[1:], rtol=5e-3)
    # and the feedback matters: at 3 s the position spread is far below the open-loop random walk's
    assert np.trace(ref[-1][:2, :2]) < 0.25 * 30 * np.trace(W[:2, :2])


def test_control_periods_that_do_not_divide_the_plan_step() -> None:
    """A 15 Hz driver: plan samples fall between ticks (1.5 periods per step); the model propagates
    from the last tick over the part of the period, as the brute force does on a 1/150 s grid."""
    X, U = _straight_plan(12, 0.2)
    h = 1.0 / 150.0
    ref = _brute_force(X, U, h, tc=1.0 / 15.0)
    cov = tracking_covariance(X, U, DT, W, GAINS, LIMITS, 1.0 / 15.0, noise_step=h)
    assert np.allclose(cov[0], ref, rtol=1e-5, atol=1e-13)


def test_straight_reference_matches_monte_carlo_of_the_linearised_and_of_the_real_law() -> None:
    X, U = _straight_plan(30, 0.2)
    cov = tracking_covariance(X, U, DT, W, GAINS, LIMITS, TC, noise_step=H)[0]
    rng = np.random.default_rng(7)
    M = 20000
    # the linearised closed loop (finite-difference Jacobians), driven by sampled noise
    x = X[0, 0]
    K = _law_jacobian(x, 0.2, 0.0)
    A, B = _motion_jacobians(x, np.array([0.2, 0.0]), H)  # (constant along a straight line)
    L = np.linalg.cholesky(W * H / DT)
    dx = np.zeros((M, 3))
    du = np.zeros((M, 2))
    lin = [dx.copy()]
    for i in range(30 * 10):
        if i % 5 == 0:
            du = -dx @ K.T
        dx = dx @ A.T + du @ B.T + rng.standard_normal((M, 3)) @ L.T
        if (i + 1) % 10 == 0:
            lin.append(dx.copy())
    emp_lin = np.einsum("kmi,kmj->kij", np.array(lin), np.array(lin)) / M
    # variances: standard error sqrt(2 / M) = 1 %
    assert np.allclose(
        np.diagonal(emp_lin[5:], axis1=1, axis2=2), np.diagonal(cov[5:], axis1=1, axis2=2), rtol=0.05
    )
    # the real law (tracking_command on exact arcs, the simulator's noise): 4000 rollouts, 2.2 % s.e.
    sim = SIM
    P = rollout_tracking(X[0, :1], X, U, DT, 4000, rng, GAINS, LIMITS, TC, sim)
    dev = P[:, 0] - X[0]
    emp = np.einsum("mki,mkj->kij", dev, dev) / len(dev)
    assert np.allclose(
        np.diagonal(emp[5:], axis1=1, axis2=2), np.diagonal(cov[5:], axis1=1, axis2=2), rtol=0.12
    )


def test_euler_turn_bias_is_that_of_the_driver_law() -> None:
    """On a steady Euler turn the plan's heading leads its chords by omega dt / 2, and Kanayama's law
    settles at a lateral offset of about k_theta / k_y * omega dt / 2 (4.5 mm here): the model's mean
    error follows the noise-free real law within 0.2 mm throughout."""
    v, w = 0.2, 0.6
    U = np.tile([v, w], (1, 60, 1))
    X = rollout(np.array([[0.0, 0.0, 0.0]]), U, DT)
    mom = tracking_moments(X, U, DT, W, GAINS, LIMITS, TC)
    real = rollout_tracking(
        X[0, :1], X, U, DT, 1, np.random.default_rng(0), GAINS, LIMITS, TC, SimSettings(step=H)
    )
    err = real[0, 0] - X[0]
    assert np.max(np.abs(mom.mean[0, :, :2] - err[:, :2])) < 2e-4
    th = X[0, :, 2]
    lateral = -np.sin(th) * mom.mean[0, :, 0] + np.cos(th) * mom.mean[0, :, 1]
    offset = GAINS.k_theta / GAINS.k_y * w * DT / 2
    assert abs(abs(lateral[-1]) - offset) < 0.2 * offset
    # the offset is of the order of the back-off z sigma (about 4 mm): no model without it can hold
    n = np.array([-np.sin(th[-1]), np.cos(th[-1])])
    z_sigma = NormalDist().inv_cdf(0.95) * np.sqrt(n @ mom.cov[0, -1, :2, :2] @ n)
    assert abs(lateral[-1]) > 0.5 * z_sigma


def _cp_interval(k: int, n: int, alpha: float) -> tuple[float, float]:
    lo = beta.ppf(alpha / 2, k, n - k + 1) if k > 0 else 0.0
    hi = beta.ppf(1 - alpha / 2, k + 1, n - k) if k < n else 1.0
    return float(lo), float(hi)


def test_back_off_from_the_moments_is_violated_at_rate_epsilon_under_the_real_law() -> None:
    """The tightening the solver would use along a constraint direction a, ``z sqrt(a^T Sigma a) - a^T
    mu``, is exceeded by the real law (2000 rollouts of tracking_command on exact arcs with the
    plan's noise) at rate epsilon, in all four directions (ahead, behind, left, right) at four times
    of a turning Euler plan below the speed limit. Each rate's two-sided Clopper-Pearson interval
    (family-wise 1e-3 over the 16) must contain epsilon: a model off by a third of sigma fails."""
    eps = 0.05
    N = 40
    w = np.where(np.arange(N) < 20, 0.8, -0.5)
    U = np.stack([np.full(N, 0.25), w], -1)[None]
    U[0, :3, 0] = [0.1, 0.175, 0.25]
    X = rollout(np.array([[0.0, 0.0, 0.3]]), U, DT)
    mom = tracking_moments(X, U, DT, W, GAINS, LIMITS, TC)
    sim = SIM
    M = 2000
    P = rollout_tracking(X[0, :1], X, U, DT, M, np.random.default_rng(11), GAINS, LIMITS, TC, sim)
    z = NormalDist().inv_cdf(1 - eps)
    for k in (10, 20, 30, 40):
        th = X[0, k, 2]
        fwd = np.array([np.cos(th), np.sin(th)])
        left = np.array([-np.sin(th), np.cos(th)])
        for a in (fwd, -fwd, left, -left):
            b = z * np.sqrt(a @ mom.cov[0, k, :2, :2] @ a) - a @ mom.mean[0, k, :2]
            n_viol = int(np.sum((P[:, 0, k, :2] - X[0, k, :2]) @ a < -b))
            lo, hi = _cp_interval(n_viol, M, 1e-3 / 16)
            assert lo <= eps <= hi, (k, a, n_viol / M)


def test_a_plan_at_the_speed_limit_lags_and_the_model_covers_the_lagging_tail() -> None:
    """At v_max the law cannot speed up: a lag once made is kept, and the along-track error is
    corrected from one side only. The real law (2000 rollouts) lags; the plain linearisation gets even
    the sign of the mean wrong; the model with the limits expects at least the real lag and spread
    (conservative, but within a factor of 2 of the spread), and its back-off in the lagging direction
    is exceeded at no more than epsilon."""
    N = 40
    U = np.tile([0.3, 0.4], (1, N, 1))
    U[0, :2, 0] = [0.1, 0.2]
    X = rollout(np.array([[0.0, 0.0, 0.0]]), U, DT)
    sat = tracking_moments(X, U, DT, W, GAINS, LIMITS, TC)
    lin = tracking_moments(X, U, DT, W, GAINS, LIMITS, TC, saturation=False)
    sim = SIM
    M = 2000
    P = rollout_tracking(X[0, :1], X, U, DT, M, np.random.default_rng(3), GAINS, LIMITS, TC, sim)
    th = X[0, :, 2]
    fwd = np.stack([np.cos(th), np.sin(th)], -1)
    along_emp = np.sum((P[:, 0, :, :2] - X[0, :, :2]) * fwd, axis=-1)  # (M, N+1), ahead > 0

    def along(m: object) -> tuple[np.ndarray, np.ndarray]:
        mu = np.sum(m.mean[0, :, :2] * fwd, axis=-1)  # type: ignore[attr-defined]
        var = np.einsum("ki,kij,kj->k", fwd, m.cov[0, :, :2, :2], fwd)  # type: ignore[attr-defined]
        return mu, np.sqrt(var)

    k = slice(10, None)
    mu_s, sd_s = (a[k] for a in along(sat))
    mu_l, _ = (a[k] for a in along(lin))
    mu_e, sd_e = along_emp.mean(axis=0)[k], along_emp.std(axis=0)[k]
    assert np.all(mu_e < -0.1e-3) and mu_e[-1] < -1e-3  # the real robot lags, more and more
    assert np.all(mu_l > 0.0)  # the plain linearisation: ahead
    assert np.all(mu_s < mu_e + 0.2e-3)  # (0.2 mm: three standard errors of the sampled mean)
    assert np.all(sd_s > 0.97 * sd_e) and np.all(sd_s < 2.0 * sd_e)
    b = NormalDist().inv_cdf(0.95) * sd_s - mu_s  # back-off of "not behind by more than b"
    behind = np.sum(along_emp[:, k] < -b, axis=0)
    lo, _ = _cp_interval(int(behind.max()), M, 2e-3)
    assert lo <= 0.05


def test_bad_shapes_are_named() -> None:
    X, U = _straight_plan(5, 0.2)
    with pytest.raises(ProblemDefinitionError, match="N\\+1"):
        tracking_moments(X[:, :-1], U, DT, W, GAINS, LIMITS, TC)
    with pytest.raises(ProblemDefinitionError, match="inputs"):
        tracking_moments(X, U[..., :1], DT, W, GAINS, LIMITS, TC)
    with pytest.raises(ProblemDefinitionError, match="control_period"):
        tracking_moments(X, U, DT, W, GAINS, LIMITS, 0.0)
    with pytest.raises(ProblemDefinitionError, match="noise"):
        tracking_moments(X, U, DT, np.eye(2), GAINS, LIMITS, TC)
