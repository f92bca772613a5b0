"""Geometry: polygon validation, inflation soundness, distances."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from formation_planner.exceptions import GeometryError
from formation_planner.geometry import ConvexPolygon, regular_polygon_normals, signed_distance
from formation_planner.safety import segments_origin_distance, segments_polygon_distance

BOX = [[1.0, -0.4], [2.0, -0.4], [2.0, 0.6], [1.0, 0.6]]


def test_box_from_vertices_is_ccw_with_outward_normals() -> None:
    p = ConvexPolygon.from_vertices(BOX[::-1])  # clockwise input is reoriented
    assert p.contains([[1.5, 0.1]])[0]
    assert not p.contains([[2.5, 0.1]])[0]
    # every normal points away from the centroid
    c = p.vertices.mean(axis=0)
    assert np.all(np.sum((p.vertices - c) * p.normals, axis=1) > 0)


def test_seed_halfspace_form_gives_the_same_box() -> None:
    # the seed's obstacle 0, L p <= b with L = [[1,0],[0,1],[0,-1],[-1,0]]
    # (read as x <= 2, y <= 0.6, -y <= 0.4, -x <= -1)
    p = ConvexPolygon.from_halfspaces([[1, 0], [0, 1], [0, -1], [-1, 0]], [2.0, 0.6, 0.4, -1.0])
    assert p.bounds() == pytest.approx((1.0, 2.0, -0.4, 0.6))


@pytest.mark.parametrize(
    ("verts", "needle"),
    [
        ([[0, 0], [1, 0], [1, 1], [0.5, 0.2], [0, 1]], "not convex"),
        ([[0, 0], [1, 1], [1, 0], [0, 1]], "self-intersecting"),
        ([[0, 0], [1, 0], [float("nan"), 1]], "NaN"),
        ([[0, 0], [1, 0]], "at least 3"),
        ([[0, 0], [1, 0], [2, 0]], "zero area"),
        ([[0, 0], [0, 0], [1, 1]], "repeated"),
        ([[0, 0], [1, 0], [2, 0], [1, 1]], "collinear"),
    ],
)
def test_bad_polygons_are_rejected_with_a_reason(verts: list[list[float]], needle: str) -> None:
    with pytest.raises(GeometryError, match=needle):
        ConvexPolygon.from_vertices(verts)


def test_unbounded_or_empty_halfspaces_are_rejected() -> None:
    with pytest.raises(GeometryError, match=r"unbounded|no bounded"):
        ConvexPolygon.from_halfspaces([[1, 0], [0, 1], [0, -1]], [1, 1, 1])
    with pytest.raises(GeometryError, match="no bounded"):
        ConvexPolygon.from_halfspaces([[1, 0], [-1, 0], [0, 1], [0, -1]], [0, -1, 1, 1])


def test_signed_distance_known_values() -> None:
    p = ConvexPolygon.from_vertices(BOX)
    d = signed_distance([[2.3, 0.1], [1.5, 0.1], [2.3, 1.0], [1.0, 0.6]], p)
    assert d == pytest.approx([0.3, -0.5, math.hypot(0.3, 0.4), 0.0], abs=1e-12)


def test_segment_distance_catches_a_segment_through_a_corner() -> None:
    p = ConvexPolygon.from_vertices(BOX)
    # both end points are 0.1 m outside, but the segment cuts the corner (2, 0.6)
    a, b = np.array([[1.9, 0.7]]), np.array([[2.1, 0.5]])
    assert signed_distance(np.vstack([a, b]), p).min() > 0.05
    assert segments_polygon_distance(a, b, p)[0] <= 0.0


@settings(max_examples=60, deadline=None)
@given(
    st.floats(-3, 3),
    st.floats(-3, 3),
    st.floats(0.01, 0.3),
    st.floats(0.2, 1.6),
)
def test_bevelled_inflation_contains_every_point_within_the_radius(
    x: float, y: float, r: float, ang: float
) -> None:
    """Soundness: a point closer than r to the obstacle is never outside the inflated polygon."""
    p = ConvexPolygon.from_vertices([[0, 0], [1.0, 0.0], [1.3, 0.8], [0.2, 1.0]])
    for poly in (p.inflated(r), p.inflated_bevelled(r, ang)):
        d = float(signed_distance([[x, y]], p)[0])
        if d < r - 1e-9:
            assert poly.contains([[x, y]], margin=-1e-9)[0]


def test_bevel_removes_the_corner_pocket() -> None:
    p = ConvexPolygon.from_vertices(BOX)
    pocket = [[2.09, 0.69]]  # 0.127 m from the corner (2, 0.6): outside the disc of radius 0.1
    assert signed_distance(pocket, p)[0] > 0.1
    assert p.inflated(0.1).contains(pocket)[0]  # square inflation wrongly keeps it out
    assert not p.inflated_bevelled(0.1, math.pi / 4).contains(pocket)[0]


@settings(max_examples=200, deadline=None)
@given(st.floats(-1, 1), st.floats(-1, 1), st.integers(4, 16))
def test_separation_polygon_implies_the_true_distance(rx: float, ry: float, faces: int) -> None:
    """Outside the polygon circumscribing the d-disc means at least d away: the sound direction."""
    d = 0.2
    S = regular_polygon_normals(faces)
    if float((S @ np.array([rx, ry])).max()) >= d:
        assert math.hypot(rx, ry) >= d - 1e-12


def test_relative_segment_distance_finds_a_swap_between_samples() -> None:
    # two robots swap sides: both samples are 0.4 m apart, they meet in between
    r0, r1 = np.array([[0.4, 0.0]]), np.array([[-0.4, 0.0]])
    assert segments_origin_distance(r0, r1)[0] == pytest.approx(0.0)
