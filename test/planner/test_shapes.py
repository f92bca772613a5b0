"""Named formation shapes and slot assignment."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from formation_planner.exceptions import ScenarioError
from formation_planner.shapes import assign_slots, formation_slots, min_cost_assignment, shape_offsets


@pytest.mark.parametrize(
    ("shape", "n"),
    [
        ("line", 2),
        ("line", 5),
        ("column", 3),
        ("triangle", 3),
        ("triangle", 6),
        ("square", 4),
        ("square", 9),
        ("diamond", 4),
        ("V", 5),
    ],
)
def test_nearest_neighbour_distance_is_the_spacing(shape: str, n: int) -> None:
    off = shape_offsets(shape, n, 0.55)
    assert off.shape == (n, 2)
    assert off.mean(axis=0) == pytest.approx([0.0, 0.0], abs=1e-12)
    d = [math.dist(a, b) for a, b in itertools.combinations(off, 2)]
    assert min(d) == pytest.approx(0.55)


def test_diamond_has_one_corner_forward() -> None:
    off = shape_offsets("diamond", 4, 0.55)
    assert off[:, 0].max() == pytest.approx(0.55 / math.sqrt(2))
    assert np.sum(np.isclose(off[:, 0], off[:, 0].max())) == 1


def test_slots_follow_centre_and_heading() -> None:
    s = formation_slots("column", 2, 1.0, [1.0, 2.0], math.pi / 2)
    # a column facing +y: the first slot is ahead (larger y)
    assert s[0] == pytest.approx([1.0, 2.5])
    assert s[1] == pytest.approx([1.0, 1.5])


@pytest.mark.parametrize(("shape", "n"), [("triangle", 4), ("square", 5), ("diamond", 2), ("hexagon", 6)])
def test_unsupported_counts_and_shapes_are_rejected(shape: str, n: int) -> None:
    with pytest.raises(ScenarioError):
        shape_offsets(shape, n, 0.5)


def test_assignment_minimises_total_squared_travel() -> None:
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    slots = np.array([[2.1, 1.0], [0.1, 1.0], [1.1, 1.0]])
    a = assign_slots(pos, slots)
    assert list(a) == [1, 2, 0]
    best = min(
        itertools.permutations(range(3)),
        key=lambda p: sum(((pos[i] - slots[p[i]]) ** 2).sum() for i in range(3)),
    )
    assert list(a) == list(best)


def test_shape_slots_are_assigned_by_path_lengths_around_obstacles() -> None:
    """A wall from the floor's top edge down to y = -1 splits the robots: the straight-line assignment
    sends each robot to the slot across the wall (1 m away, but 4+ m round its end); the path-length
    assignment keeps each on its own side (2.3 m, straight)."""
    from formation_planner.guide import path_lengths
    from formation_planner.scenario import scenario_from_dict

    wall = [[-0.1, -1.0], [0.1, -1.0], [0.1, 1.5], [-0.1, 1.5]]
    starts = np.array([[-0.5, 1.0], [0.5, -1.3]])
    slots = np.array([[0.5, 1.0], [-0.5, -1.3]])
    assert assign_slots(starts, slots).tolist() == [0, 1]  # straight line: across the wall
    sc = scenario_from_dict(
        {
            "arena": {"x": [-2.0, 2.0], "y": [-1.5, 1.5]},
            "robots": [{"id": "a", "radius": 0.08, "start": [-0.5, 1.0, 0.0], "goal": [-1.5, 0.0]}],
            "obstacles": [{"vertices": wall}],
        }
    )
    L = path_lengths(sc.obstacles, sc.arena, starts, [0.08, 0.08], slots)
    assert L[0, 1] == pytest.approx(2.3, abs=1e-6) and L[1, 0] == pytest.approx(2.3, abs=1e-6)
    assert L[0, 0] > 4.0 and L[1, 1] == pytest.approx(1.0, abs=1e-6)
    assert assign_slots(starts, slots, L).tolist() == [1, 0]
    # the same through a scenario file's named shape: the slots of a 2-robot line through both points
    gap = slots[0] - slots[1]
    lateral = math.atan2(gap[1], gap[0])
    shaped = scenario_from_dict(
        {
            "arena": {"x": [-2.0, 2.0], "y": [-1.5, 1.5]},
            "robots": [
                {"id": "a", "radius": 0.08, "start": [-0.5, 1.0, 0.0]},
                {"id": "b", "radius": 0.08, "start": [0.5, -1.3, 0.0]},
            ],
            "obstacles": [{"vertices": wall}],
            "formation": {
                "leader": "a",
                "shape": "line",
                "spacing": float(np.linalg.norm(gap)),
                "heading": lateral - math.pi / 2,
                "centre": list((slots[0] + slots[1]) / 2),
            },
        }
    )
    assert shaped.robot("a").goal == pytest.approx((-0.5, -1.3), abs=1e-9)
    assert shaped.robot("b").goal == pytest.approx((0.5, 1.0), abs=1e-9)


@settings(max_examples=300, deadline=None)
@given(
    st.integers(1, 6).flatmap(
        lambda n: st.lists(
            st.lists(st.floats(-100, 100, allow_nan=False), min_size=n, max_size=n), min_size=n, max_size=n
        )
    )
)
def test_min_cost_assignment_is_optimal_against_brute_force(rows) -> None:
    cost = np.array(rows, dtype=float)
    n = len(cost)
    a = min_cost_assignment(cost)
    assert sorted(a.tolist()) == list(range(n))  # a permutation
    best = min(sum(cost[i, p[i]] for i in range(n)) for p in itertools.permutations(range(n)))
    assert sum(cost[i, a[i]] for i in range(n)) == pytest.approx(best, abs=1e-9 * (1 + abs(best)))


def test_min_cost_assignment_agrees_with_scipy_on_larger_problems() -> None:
    from scipy.optimize import linear_sum_assignment  # the reference, in the test process only

    rng = np.random.default_rng(3)
    for n in (7, 12, 30):
        cost = rng.normal(size=(n, n)) ** 2
        rows, cols = linear_sum_assignment(cost)
        ours = min_cost_assignment(cost)
        assert cost[np.arange(n), ours].sum() == pytest.approx(cost[rows, cols].sum(), rel=1e-12)
    with pytest.raises(ScenarioError, match="square"):
        min_cost_assignment(np.zeros((2, 3)))
    with pytest.raises(ScenarioError, match="finite"):
        assign_slots([[1e200, 0.0], [0.0, 0.0]], [[0.0, 0.0], [1.0, 0.0]])
