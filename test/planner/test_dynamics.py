"""Unicycle model pieces and plan containers."""

from __future__ import annotations

import numpy as np
import pytest

from formation_planner.dynamics import integrate_exact, linearise, midpoint_step, rollout
from formation_planner.plan import Plan


def test_linearisation_matches_finite_differences() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(5, 3))
    u = rng.normal(size=(5, 2))
    dt = 0.2
    A, B, c = linearise(x, u, dt)
    from formation_planner.dynamics import euler_step

    eps = 1e-6
    for i in range(3):
        dx = np.zeros(3)
        dx[i] = eps
        fd = (euler_step(x + dx, u, dt) - euler_step(x - dx, u, dt)) / (2 * eps)
        assert A[:, :, i] == pytest.approx(fd, abs=1e-7)
    for j in range(2):
        du = np.zeros(2)
        du[j] = eps
        fd = (euler_step(x, u + du, dt) - euler_step(x, u - du, dt)) / (2 * eps)
        assert B[:, :, j] == pytest.approx(fd, abs=1e-7)
    # the affine term makes the expansion exact at the nominal
    assert np.einsum("nij,nj->ni", A, x) + np.einsum("nij,nj->ni", B, u) + c == pytest.approx(
        euler_step(x, u, dt)
    )


def test_midpoint_step_follows_the_arc_better_than_euler() -> None:
    x = np.array([[0.0, 0.0, 0.3]])
    u = np.array([[0.3, 1.5]])
    dt = 0.2
    exact = integrate_exact(x, u[:, 0], u[:, 1], dt)
    from formation_planner.dynamics import euler_step

    e_euler = np.linalg.norm(euler_step(x, u, dt)[0, :2] - exact[0, :2])
    e_mid = np.linalg.norm(midpoint_step(x, u, dt)[0, :2] - exact[0, :2])
    assert e_euler > 8e-3  # the seed's Euler chord misses the arc by about v dt sin(omega dt / 2)
    assert e_mid < 5e-4


def test_rollout_of_a_constant_turn_closes_a_circle() -> None:
    # 0.3 m/s at 1.0 rad/s for 2 pi seconds: back to the start (midpoint steps, 200 of them)
    N = 200
    dt = 2 * np.pi / N
    xs = rollout(np.zeros((1, 3)), np.tile([0.3, 1.0], (1, N, 1)), dt, midpoint=True)
    assert np.linalg.norm(xs[0, -1, :2]) < 1e-3


def test_plan_trimming_keeps_the_samples() -> None:
    st = np.zeros((1, 5, 3))
    st[0, :, 0] = [0, 1, 2, 3, 4]
    p = Plan(("a",), 10.0, 0.5, st, np.ones((1, 4, 2)))
    t = p.trimmed(11.2)  # 2.4 steps in: drops two whole steps
    assert t.t0 == pytest.approx(11.0)
    assert t.states[0, :, 0] == pytest.approx([2, 3, 4, 4, 4])
    assert np.all(t.inputs[0, 2:] == 0)  # at rest after the original end
    assert p.sample(10.25)[0, 0] == pytest.approx(0.5)
    assert p.sample(99.0)[0, 0] == pytest.approx(4.0)
    assert np.all(p.input_at(99.0) == 0)


def test_plan_shapes_are_checked() -> None:
    from formation_planner.exceptions import ProblemDefinitionError

    with pytest.raises(ProblemDefinitionError, match="inputs must have shape"):
        Plan(("a",), 0.0, 0.5, np.zeros((1, 5, 3)), np.zeros((1, 5, 2)))
