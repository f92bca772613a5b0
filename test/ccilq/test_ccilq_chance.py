"""Chance-constraint pieces: closed-loop covariance, Gaussian back-offs, the signed-distance linearisation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

from formation_planner.ccilq import (
    chance_tightening,
    clopper_pearson,
    gaussian_quantile,
    polygon_distance,
    propagate_covariance,
)
from formation_planner.exceptions import ProblemDefinitionError
from formation_planner.geometry import ConvexPolygon, signed_distance


def test_closed_loop_covariance_matches_the_formula_and_sampled_rollouts() -> None:
    rng = np.random.default_rng(0)
    N, n, m = 15, 3, 2
    A = np.eye(n) + 0.1 * rng.normal(size=(N, n, n))
    B = 0.2 * rng.normal(size=(N, n, m))
    K = rng.normal(size=(N, m, n))
    W = np.diag([0.02, 0.01, 0.005])
    S0 = 0.01 * np.eye(n)
    F = A - B @ K
    cov = propagate_covariance(F, W, S0)
    # the formula, step by step
    S = S0.copy()
    for k in range(N):
        S = (A[k] - B[k] @ K[k]) @ S @ (A[k] - B[k] @ K[k]).T + W
        assert cov[k + 1] == pytest.approx(S, rel=1e-12, abs=1e-15)
    # the open-loop recursion (A Sigma A^T + W) is a different answer: the feedback matters
    S_open = S0.copy()
    for k in range(N):
        S_open = A[k] @ S_open @ A[k].T + W
    assert not np.allclose(S_open, cov[-1], rtol=0.05)
    # and sampled linear closed-loop rollouts have that covariance (loose: 20 000 samples)
    M = 20000
    x = rng.multivariate_normal(np.zeros(n), S0, size=M)
    for k in range(N):
        x = x @ F[k].T + rng.multivariate_normal(np.zeros(n), W, size=M)
    emp = np.cov(x.T)
    assert emp == pytest.approx(cov[-1], rel=0.06, abs=2e-3 * np.abs(cov[-1]).max())


def test_gaussian_quantile_and_back_off_give_the_stated_probability() -> None:
    assert gaussian_quantile(0.05) == pytest.approx(1.6448536269514722)
    assert gaussian_quantile(0.5) == pytest.approx(0.0, abs=1e-15)
    assert gaussian_quantile(0.001) == pytest.approx(3.090232306167813)
    rng = np.random.default_rng(1)
    for _ in range(10):
        a = rng.normal(size=2)
        L = rng.normal(size=(2, 2))
        cov = L @ L.T + 0.01 * np.eye(2)
        eps = float(rng.uniform(0.01, 0.3))
        back = float(chance_tightening(a, cov, eps))
        sigma = float(np.sqrt(a @ cov @ a))
        assert back == pytest.approx(norm.ppf(1 - eps) * sigma)
        # with a^T p_bar = c + back, the constraint a^T p >= c holds with probability exactly 1 - eps
        assert norm.cdf(back / sigma) == pytest.approx(1 - eps)
    # batched shapes broadcast
    out = chance_tightening(np.ones((4, 5, 2)), np.eye(2)[None, None], 0.1)
    assert out.shape == (4, 5)
    with pytest.raises(ProblemDefinitionError):
        gaussian_quantile(0.0)


def test_polygon_distance_is_the_signed_distance_with_its_gradient() -> None:
    poly = ConvexPolygon.from_vertices([[1.0, -0.4], [2.0, -0.4], [2.0, 0.6], [1.0, 0.6]])
    tri = ConvexPolygon.from_vertices([[0.0, 0.0], [1.0, 0.2], [0.3, 0.9]])
    rng = np.random.default_rng(2)
    for P in (poly, tri):
        pts = rng.uniform(-1.0, 3.0, size=(400, 2))
        sd, grad = polygon_distance(pts, P)
        assert sd == pytest.approx(signed_distance(pts, P), abs=1e-12)
        assert np.linalg.norm(grad, axis=1) == pytest.approx(1.0)
        h = 1e-6
        for d in (np.array([h, 0.0]), np.array([0.0, h])):
            fd = (signed_distance(pts + d, P) - signed_distance(pts - d, P)) / (2 * h)
            smooth = np.abs(fd - (grad @ d) / h) < 1e-4
            assert smooth.mean() > 0.95  # all but points on a medial axis


def test_signed_distance_linearisation_is_a_lower_bound_so_the_reformulation_is_conservative() -> None:
    """sd of a convex set is convex: sd(p) >= sd(p_bar) + n^T (p - p_bar) for every p."""
    poly = ConvexPolygon.from_vertices([[-2.0, -0.95], [-1.0, -0.95], [-1.0, 0.0], [-2.0, 0.0]])
    rng = np.random.default_rng(3)
    bars = rng.uniform(-3.0, 0.5, size=(50, 2))
    sd_bar, n = polygon_distance(bars, poly)
    for b, s0, nb in zip(bars, sd_bar, n, strict=True):
        p = b + rng.normal(scale=0.3, size=(200, 2))
        lin = s0 + (p - b) @ nb
        assert np.all(signed_distance(p, poly) >= lin - 1e-12)


def test_clopper_pearson_bounds_bracket_the_rate() -> None:
    lo, hi = clopper_pearson(np.array([0, 5, 50, 100]), 100, 0.95)
    assert lo[0] == 0.0 and hi[-1] == 1.0
    rates = np.array([0, 5, 50, 100]) / 100
    assert np.all(lo <= rates) and np.all(hi >= rates)
    # known value: 0 of 100 -> upper bound 1 - 0.05^(1/100)
    assert hi[0] == pytest.approx(1 - 0.05 ** (1 / 100))
