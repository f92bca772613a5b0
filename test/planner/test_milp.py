"""The MILP formulation and solver against known answers (hand solutions and exhaustive enumeration)."""

from __future__ import annotations

import dataclasses
import itertools
import math

import highspy
import numpy as np
import pytest

from formation_planner.geometry import ConvexPolygon, regular_polygon_normals
from formation_planner.milp import MilpProblem, SolveStatus, build_model, solve_milp


def tiny_problem(
    x0: list[list[float]],
    goals: list[list[float]],
    N: int = 3,
    dt: float = 1.0,
    weights: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0),
    obstacles: list[ConvexPolygon] | None = None,
    clearance: float = 0.0,
    d_pair: float = 0.2,
    box: float = 3.0,
    decision_band: float = 1e9,
) -> MilpProblem:
    """A hand-sized problem: nominal at rest along the initial heading, boxes of half-width ``box``."""
    X0 = np.array(x0, dtype=float)
    R = len(X0)
    G = np.array(goals, dtype=float)
    nom = np.repeat(X0[:, None, :], N + 1, axis=1)
    obs = obstacles or []
    F = max((len(o.normals) for o in obs), default=1)
    offs = np.full((R, len(obs), N, F), np.nan)
    for k, o in enumerate(obs):
        offs[:, k, :, : o.n_faces] = o.offsets + clearance
    lo = np.repeat((X0[:, :2] - box)[:, None, :], N + 1, axis=1)
    hi = np.repeat((X0[:, :2] + box)[:, None, :], N + 1, axis=1)
    lo[:, 0] = hi[:, 0] = X0[:, :2]
    return MilpProblem(
        dt=dt,
        x0=X0,
        nominal_states=nom,
        nominal_inputs=np.zeros((R, N, 2)),
        goal_targets=np.repeat(G[:, None, :], N, axis=1),
        reference=np.repeat(G[:, None, :], N, axis=1),
        leader=0,
        offsets=np.zeros((R, 2)),
        followers=np.zeros(R, dtype=bool),
        weights=weights,
        v_min=0.0,
        v_max=0.3,
        omega_max=2.0,
        box_lo=lo,
        box_hi=hi,
        heading_trust=0.5,
        obstacle_normals=[o.normals for o in obs],
        obstacle_offsets=offs,
        pair_dmin=np.full((R, R, N), d_pair),
        separation_normals=regular_polygon_normals(8),
        obstacle_soft=np.zeros((R, len(obs), N)),
        pair_soft=np.zeros((R, R, N)),
        decision_band=decision_band,
    )


def test_free_space_lp_hand_solution() -> None:
    """One robot at the origin facing its goal 1 m ahead, v_max 0.3, dt 1, N 2: full speed, and the
    goal term sum |x_k - 1| = 0.7 + 0.4; smoothness 0.45 * dt * (0.3 + 0.3)."""
    p = tiny_problem([[0.0, 0.0, 0.0]], [[1.0, 0.0]], N=2, weights=(1.0, 0.45, 0.0, 0.0))
    sol = solve_milp(p, time_limit=10.0)
    assert sol.status is SolveStatus.OPTIMAL
    assert sol.states is not None
    assert sol.states[0, :, 0] == pytest.approx([0.0, 0.3, 0.6], abs=1e-7)
    assert sol.states[0, :, 1] == pytest.approx([0.0, 0.0, 0.0], abs=1e-7)
    assert sol.objective == pytest.approx(0.7 + 0.4 + 0.45 * 0.6, abs=1e-7)


def test_wall_milp_hand_solution() -> None:
    """A wall x in [0.5, 1], y in [-1, 1] between the robot (origin, facing +x) and its goal (2, 0):
    in three steps of at most 0.3 m the robot can only stop at the wall: x = 0.3, 0.5, 0.5, so the
    goal term is 1.7 + 1.5 + 1.5 = 4.7."""
    wall = ConvexPolygon.from_vertices([[0.5, -1.0], [1.0, -1.0], [1.0, 1.0], [0.5, 1.0]])
    p = tiny_problem([[0.0, 0.0, 0.0]], [[2.0, 0.0]], N=3, obstacles=[wall])
    sol = solve_milp(p, time_limit=10.0, improve="highs", prune=False, warm_start=False)
    assert sol.status is SolveStatus.OPTIMAL
    assert sol.objective == pytest.approx(4.7, abs=1e-6)
    assert sol.states is not None
    assert sol.states[0, :, 0] == pytest.approx([0.0, 0.3, 0.5, 0.5], abs=1e-6)


def enumerate_optimum(p: MilpProblem, prune: bool) -> float:
    """Exact MILP optimum by solving the LP of every assignment of faces to disjunctions."""
    m, L, D = build_model(p, prune)
    lp, _integ = m.highs_lp()
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.passModel(lp)
    groups = [np.flatnonzero(L.z_group == g) for g in range(D.n_groups)]
    best = math.inf
    Z = L.Z.astype(np.int32)
    for choice in itertools.product(*groups):
        z = np.zeros(len(Z))
        z[list(choice)] = 1.0
        h.changeColsBounds(len(Z), Z, z, z)
        h.run()
        if h.getModelStatus() == highspy.HighsModelStatus.kOptimal:
            best = min(best, h.getInfo().objective_function_value)
    return best


def corner_problem(N: int = 3) -> MilpProblem:
    """A robot whose goal hides behind a box corner: the cheapest path changes faces mid-way."""
    box = ConvexPolygon.from_vertices([[0.25, -0.6], [0.6, -0.6], [0.6, 0.15], [0.25, 0.15]])
    return tiny_problem(
        [[0.0, 0.0, 0.0]],
        [[0.9, -0.3]],
        N=N,
        dt=0.8,
        obstacles=[box],
        clearance=0.02,
        weights=(1.0, 0.1, 0.0, 0.0),
        box=1.0,
    )


def test_tiny_milp_equals_exhaustive_enumeration() -> None:
    """The hand-checkable optimum (every face assignment's LP, enumerated) is what both improvement
    modes return, with an OPTIMAL status: the problem is small enough for no excuse. The enumeration
    runs HiGHS with its default threads first, so this also checks that a solve still works after
    another HiGHS user in the process (a shared thread scheduler)."""
    p = corner_problem()
    exact = enumerate_optimum(p, prune=False)
    assert math.isfinite(exact)
    sol = solve_milp(p, time_limit=20.0, improve="highs", prune=False, improve_max_solves=1000)
    assert sol.status is SolveStatus.OPTIMAL, sol.message  # branch-and-cut proves it
    assert sol.objective == pytest.approx(exact, abs=1e-6)
    # the local search cannot prove optimality (it says feasible) but finds the same optimum here
    sol = solve_milp(p, time_limit=20.0, improve="local", prune=False, improve_max_solves=1000)
    assert sol.status in (SolveStatus.OPTIMAL, SolveStatus.FEASIBLE), sol.message
    assert sol.objective == pytest.approx(exact, abs=1e-6)


def test_pruning_rules_1_and_2_are_exact() -> None:
    """Dropping disjunctions already satisfied in the boxes and faces no box point can satisfy changes
    nothing: the optimum is the same, with fewer binaries."""
    p = corner_problem()
    _m0, _, d0 = build_model(p, prune=False)
    _m1, _, d1 = build_model(p, prune=True)
    assert d1.n_z < d0.n_z
    assert enumerate_optimum(p, prune=True) == pytest.approx(enumerate_optimum(p, prune=False), abs=1e-7)


def test_big_m_is_tight_per_row() -> None:
    """Each binary's coefficient is c - min over the box of n . q (never a fixed 5000)."""
    p = corner_problem()
    m, L, _D = build_model(p, prune=False)
    lp, _ = m.highs_lp()
    A = np.zeros((lp.num_row_, lp.num_col_))
    start = np.asarray(lp.a_matrix_.start_)
    for j in range(lp.num_col_):
        for k in range(start[j], start[j + 1]):
            A[lp.a_matrix_.index_[k], j] = lp.a_matrix_.value_[k]
    normals = p.obstacle_normals[0]
    for i, z in enumerate(L.Z):
        f, k = int(L.z_face[i]), int(L.z_seg[i])
        for end, row in enumerate(L.z_rows[i]):
            lo, hi = p.box_lo[0, k + end], p.box_hi[0, k + end]
            n = normals[f]
            min_np = float(n @ (0.5 * (lo + hi)) - np.abs(n) @ (0.5 * (hi - lo)))
            c = float(p.obstacle_offsets[0, 0, k, f])
            assert -A[row, z] == pytest.approx(max(c - min_np, 0.0), abs=1e-9)
            assert -A[row, z] < 10.0


def test_local_search_and_branch_and_cut_reach_the_exact_optimum() -> None:
    """On several corner geometries: HiGHS branch-and-cut returns the enumerated optimum with an
    OPTIMAL status, and the dual-guided local search returns the same objective; it claims OPTIMAL
    only when it is (here it says feasible: it proves nothing)."""
    for goal_y, N in itertools.product((-0.3, -0.5, 0.4), (2, 3)):
        p = dataclasses.replace(corner_problem(N), goal_targets=np.full((1, N, 2), [0.9, goal_y]))
        exact = enumerate_optimum(p, prune=False)
        bc = solve_milp(p, time_limit=20.0, improve="highs", prune=False, improve_max_solves=1000)
        assert bc.status is SolveStatus.OPTIMAL, (goal_y, N, bc.message)
        assert bc.objective == pytest.approx(exact, abs=1e-6)
        ls = solve_milp(p, time_limit=20.0, improve="local", prune=False, improve_max_solves=1000)
        assert ls.status in (SolveStatus.OPTIMAL, SolveStatus.FEASIBLE), (goal_y, N, ls.message)
        assert ls.objective == pytest.approx(exact, abs=1e-6), (goal_y, N)


def test_segments_stay_outside_between_samples() -> None:
    """Long steps (0.6 s at 0.3 m/s) around a box corner: a formulation that only constrained the
    samples could cut the corner; every planned segment keeps the body clear of the raw obstacle."""
    from formation_planner.planner import MilpPlanner
    from formation_planner.safety import segments_polygon_distance
    from formation_planner.scenario import scenario_from_dict

    scen = scenario_from_dict(
        {
            "arena": {"x": [-2, 2], "y": [-2, 2]},
            "robots": [{"id": "r1", "radius": 0.08, "start": [-1.0, 0.6, 0.0], "goal": [1.0, -0.8]}],
            "obstacles": [{"vertices": [[-0.3, -1.0], [0.3, -1.0], [0.3, 0.3], [-0.3, 0.3]]}],
            "planner": {"milp": {"dt": 0.6, "horizon": 8, "time_limit": 5.0, "improve_time_limit": 2.0}},
        }
    )
    planner = MilpPlanner(scen)
    res = planner.plan(0.0, scen.starts)
    for _ in range(3):  # a few replans on the plan itself
        res = planner.plan(res.plan.t0 + 0.6, res.plan.states[:, 1])
    assert res.status.is_new_plan
    P = res.plan.states[0, :, :2]
    box = scen.obstacles[0]
    d = segments_polygon_distance(P[:-1], P[1:], box)
    assert d.min() >= 0.08 - 1e-6
    assert d.min() < 0.12  # it passed close: the constraint was active
    assert P[-1, 0] > 0.3 + 0.08  # and went past the box


def test_pair_separation_holds_between_samples() -> None:
    """Two robots facing each other on a line: no crossing through each other between samples."""
    from formation_planner.safety import segments_origin_distance

    p = tiny_problem(
        [[-0.5, 0.0, 0.0], [0.5, 0.02, math.pi]], [[0.6, 0.0], [-0.6, 0.0]], N=4, dt=0.5, d_pair=0.2
    )
    sol = solve_milp(p, time_limit=20.0, improve="highs", prune=False, warm_start=False)
    assert sol.states is not None
    rel = sol.states[0, :, :2] - sol.states[1, :, :2]
    assert segments_origin_distance(rel[:-1], rel[1:]).min() >= 0.2 - 1e-6


def test_problem_shapes_are_checked() -> None:
    from formation_planner.exceptions import ProblemDefinitionError

    p = tiny_problem([[0.0, 0.0, 0.0]], [[1.0, 0.0]])
    with pytest.raises(ProblemDefinitionError, match="goal_targets must have shape"):
        solve_milp(dataclasses.replace(p, goal_targets=np.zeros((1, 2, 2))), time_limit=1.0)
    with pytest.raises(ProblemDefinitionError, match="x0 contains NaN"):
        solve_milp(dataclasses.replace(p, x0=np.array([[np.nan, 0.0, 0.0]])), time_limit=1.0)
