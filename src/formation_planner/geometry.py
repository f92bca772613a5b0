"""Planar geometry: convex polygons, inflation, signed distances.

Entry points
------------
:class:`ConvexPolygon`
    A validated convex polygon, from vertices (:meth:`ConvexPolygon.from_vertices`) or from the seed's
    half-plane form ``{p : L p <= b}`` (:meth:`ConvexPolygon.from_halfspaces`).
:func:`signed_distance`
    Exact Euclidean signed distance from points to a polygon (negative inside).

All lengths are in metres. Arrays of points have shape ``(n, 2)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .exceptions import GeometryError

FloatArray = NDArray[np.float64]

_EPS = 1e-9


def _as_points(points: ArrayLike, what: str) -> FloatArray:
    arr = np.asarray(points, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise GeometryError(f"{what} must have shape (n, 2), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise GeometryError(f"{what} contains NaN or infinite values: {arr.tolist()}")
    return arr


def _segments_properly_intersect(a: FloatArray, b: FloatArray, c: FloatArray, d: FloatArray) -> bool:
    def orient(p: FloatArray, q: FloatArray, r: FloatArray) -> float:
        return float((q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]))

    o1, o2, o3, o4 = orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b)
    return (o1 * o2 < -_EPS) and (o3 * o4 < -_EPS)


@dataclass(frozen=True, eq=False)
class ConvexPolygon:
    """A convex polygon with counter-clockwise vertices and outward unit face normals.

    The interior is ``{p : normals @ p < offsets}``; a point is outside when at least one face has
    ``normals[f] @ p >= offsets[f]``. Face ``f`` joins ``vertices[f]`` to ``vertices[f + 1]``.

    Attributes
    ----------
    vertices : ndarray, shape (V, 2)
        Counter-clockwise vertices, metres.
    normals : ndarray, shape (V, 2)
        Outward unit normal of each face.
    offsets : ndarray, shape (V,)
        ``normals[f] @ vertices[f]`` for each face, metres.
    """

    vertices: FloatArray
    normals: FloatArray = field(repr=False)
    offsets: FloatArray = field(repr=False)

    @classmethod
    def from_vertices(cls, vertices: ArrayLike) -> ConvexPolygon:
        """Validate vertices (either orientation) and build the polygon.

        Raises
        ------
        GeometryError
            On NaN, fewer than three distinct vertices, repeated or collinear vertices, zero area,
            self-intersection or non-convexity.
        """
        v = _as_points(vertices, "polygon vertices")
        if len(v) < 3:
            raise GeometryError(f"a polygon needs at least 3 vertices, got {len(v)}")
        nxt = np.roll(v, -1, axis=0)
        edge_len = np.linalg.norm(nxt - v, axis=1)
        if np.any(edge_len < 1e-9):
            raise GeometryError(f"polygon has repeated consecutive vertices: {v.tolist()}")
        n = len(v)
        for i in range(n):
            for j in range(i + 2, n):
                if i == 0 and j == n - 1:
                    continue
                if _segments_properly_intersect(v[i], v[(i + 1) % n], v[j], v[(j + 1) % n]):
                    raise GeometryError(f"polygon is self-intersecting (edges {i} and {j}): {v.tolist()}")
        area2 = float(np.sum(v[:, 0] * nxt[:, 1] - nxt[:, 0] * v[:, 1]))
        if abs(area2) < 1e-12:
            raise GeometryError(f"polygon has zero area: {v.tolist()}")
        if area2 < 0:
            v = v[::-1].copy()
            nxt = np.roll(v, -1, axis=0)
        e = nxt - v
        e_next = np.roll(e, -1, axis=0)
        cross = e[:, 0] * e_next[:, 1] - e[:, 1] * e_next[:, 0]
        scale = np.linalg.norm(e, axis=1) * np.linalg.norm(e_next, axis=1)
        if np.any(cross / scale < -1e-9):
            raise GeometryError(f"polygon is not convex: {v.tolist()}")
        if np.any(np.abs(cross / scale) <= 1e-9):
            raise GeometryError(f"polygon has collinear consecutive edges (merge them): {v.tolist()}")
        # Winding number 1 for a CCW convex polygon: total turning 2*pi rules out star shapes.
        turn = np.arctan2(cross, np.sum(e * e_next, axis=1))
        if abs(float(np.sum(turn)) - 2 * np.pi) > 1e-6:
            raise GeometryError(f"polygon winds more than once (self-intersecting): {v.tolist()}")
        normals = np.stack([e[:, 1], -e[:, 0]], axis=1) / np.linalg.norm(e, axis=1)[:, None]
        offsets = np.sum(normals * v, axis=1)
        return cls(vertices=v, normals=normals, offsets=offsets)

    @classmethod
    def from_halfspaces(cls, L: ArrayLike, b: ArrayLike) -> ConvexPolygon:
        """Build the polygon ``{p : L p <= b}`` (the seed's obstacle form).

        Raises
        ------
        GeometryError
            If shapes disagree, values are not finite, a row of ``L`` is zero, or the set is empty,
            unbounded or has no interior.
        """
        La = np.asarray(L, dtype=float)
        ba = np.asarray(b, dtype=float).reshape(-1)
        if La.ndim != 2 or La.shape[1] != 2:
            raise GeometryError(f"L must have shape (F, 2), got {La.shape}")
        if ba.shape != (La.shape[0],):
            raise GeometryError(f"b must have shape ({La.shape[0]},) to match L, got {np.shape(b)}")
        if La.shape[0] < 3:
            raise GeometryError(f"a bounded polygon needs at least 3 half-planes, got {La.shape[0]}")
        if not (np.all(np.isfinite(La)) and np.all(np.isfinite(ba))):
            raise GeometryError(f"L or b contains NaN or infinite values: L={La.tolist()}, b={ba.tolist()}")
        norms = np.linalg.norm(La, axis=1)
        if np.any(norms < 1e-12):
            raise GeometryError(f"L has a zero row: {La.tolist()}")
        Ln, bn = La / norms[:, None], ba / norms
        pts = []
        for i in range(len(Ln)):
            for j in range(i + 1, len(Ln)):
                det = Ln[i, 0] * Ln[j, 1] - Ln[i, 1] * Ln[j, 0]
                if abs(det) < 1e-12:
                    continue
                p = np.linalg.solve(np.array([Ln[i], Ln[j]]), np.array([bn[i], bn[j]]))
                if np.all(Ln @ p <= bn + 1e-9):
                    pts.append(p)
        if len(pts) < 3:
            raise GeometryError(
                f"half-planes L p <= b define no bounded polygon: L={La.tolist()}, b={ba.tolist()}"
            )
        P = np.unique(np.round(np.array(pts), 12), axis=0)
        c = P.mean(axis=0)
        # Unbounded sets: some direction d with L d <= 0 for every row.
        ang = np.linspace(0, 2 * np.pi, 720, endpoint=False)
        dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        if np.any(np.all(dirs @ Ln.T <= 1e-12, axis=1)):
            raise GeometryError(f"half-planes L p <= b are unbounded: L={La.tolist()}, b={ba.tolist()}")
        order = np.argsort(np.arctan2(P[:, 1] - c[1], P[:, 0] - c[0]))
        P = P[order]
        # Drop collinear points (from redundant half-planes).
        keep = []
        n = len(P)
        for i in range(n):
            a, m, z = P[i - 1], P[i], P[(i + 1) % n]
            cr = (m[0] - a[0]) * (z[1] - a[1]) - (m[1] - a[1]) * (z[0] - a[0])
            if abs(cr) > 1e-10:
                keep.append(m)
        return cls.from_vertices(np.array(keep))

    @property
    def n_faces(self) -> int:
        return len(self.vertices)

    def inflated(self, radius: float) -> ConvexPolygon:
        """Push every face out by ``radius`` (metres).

        The result contains the Minkowski sum of the polygon and a disc of that radius (it has sharp
        corners where the exact sum is rounded), so a point outside it is at least ``radius`` from the
        polygon: the conservative, sound direction for collision avoidance.
        """
        if not np.isfinite(radius) or radius < 0:
            raise GeometryError(f"inflation radius must be finite and >= 0, got {radius}")
        if radius == 0:
            return self
        off = self.offsets + radius
        n = self.n_faces
        verts = np.empty_like(self.vertices)
        for f in range(n):
            g = (f - 1) % n  # faces g and f meet at vertex f
            A = np.array([self.normals[g], self.normals[f]])
            verts[f] = np.linalg.solve(A, np.array([off[g], off[f]]))
        return ConvexPolygon(vertices=verts, normals=self.normals.copy(), offsets=off)

    def translated(self, d: ArrayLike) -> ConvexPolygon:
        """The polygon moved by ``d`` (2,), m."""
        dv = np.asarray(d, dtype=float).reshape(2)
        return ConvexPolygon(
            vertices=self.vertices + dv, normals=self.normals.copy(), offsets=self.offsets + self.normals @ dv
        )

    def support(self, directions: ArrayLike) -> FloatArray:
        """Support function ``max over the polygon of d . p`` for unit directions (K, 2): shape (K,)."""
        d = np.atleast_2d(np.asarray(directions, dtype=float))
        return np.asarray((self.vertices @ d.T).max(axis=0))

    def bevel_normals(self, max_angle: float) -> FloatArray:
        """The face normals plus bevel normals at every vertex whose exterior angle exceeds ``max_angle``.

        At such a vertex, ``ceil(angle / max_angle) - 1`` extra unit normals split the turn evenly. With
        offsets ``support(normals) + r`` they describe a polygon that still contains every point within
        ``r`` of this one (a support line of the rounded Minkowski corner) but cuts the square pocket
        that plain face offsets leave at each corner. Shape (F', 2), in counter-clockwise order.
        """
        if not max_angle > 0:
            raise GeometryError(f"bevel angle must be > 0, got {max_angle}")
        out = []
        n = self.n_faces
        for f in range(n):
            g = (f - 1) % n  # faces g then f meet at vertex f
            a0 = float(np.arctan2(self.normals[g, 1], self.normals[g, 0]))
            a1 = float(np.arctan2(self.normals[f, 1], self.normals[f, 0]))
            turn = (a1 - a0) % (2 * np.pi)
            extra = int(np.ceil(turn / max_angle - 1e-9)) - 1
            for j in range(1, extra + 1):
                a = a0 + turn * j / (extra + 1)
                out.append([np.cos(a), np.sin(a)])
            out.append(list(self.normals[f]))
        return np.array(out)

    def inflated_bevelled(self, radius: float, max_angle: float) -> ConvexPolygon:
        """:meth:`inflated` with bevelled corners (see :meth:`bevel_normals`): a tighter sound cover."""
        normals = self.bevel_normals(max_angle)
        return ConvexPolygon.from_halfspaces(normals, self.support(normals) + radius)

    def contains(self, points: ArrayLike, margin: float = 0.0) -> NDArray[np.bool_]:
        """True for points strictly deeper than ``margin`` inside the polygon."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        return np.all(p @ self.normals.T < self.offsets - margin, axis=1)

    def bounds(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the vertices."""
        v = self.vertices
        return float(v[:, 0].min()), float(v[:, 0].max()), float(v[:, 1].min()), float(v[:, 1].max())


def point_segment_distance(p: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """Distance from points ``p`` (n, 2) to segment ``a``–``b`` (each shape (2,)). Returns shape (n,)."""
    ab = b - a
    L2 = float(ab @ ab)
    t = np.zeros(len(p)) if L2 < 1e-18 else np.clip((p - a) @ ab / L2, 0.0, 1.0)
    proj = a + t[:, None] * ab
    return np.asarray(np.linalg.norm(p - proj, axis=1))


def signed_distance(points: ArrayLike, poly: ConvexPolygon) -> FloatArray:
    """Exact Euclidean signed distance from points (n, 2) to ``poly``: positive outside, negative inside."""
    p = np.atleast_2d(np.asarray(points, dtype=float))
    v = poly.vertices
    nxt = np.roll(v, -1, axis=0)
    d = np.full(len(p), np.inf)
    for a, b in zip(v, nxt, strict=True):
        d = np.minimum(d, point_segment_distance(p, a, b))
    face_depth = p @ poly.normals.T - poly.offsets  # (n, F), all < 0 inside
    inside = np.all(face_depth < 0, axis=1)
    return np.where(inside, face_depth.max(axis=1), d)


def regular_polygon_normals(n_faces: int, phase: float = 0.0) -> FloatArray:
    """Unit normals of a regular ``n_faces``-gon, shape (n_faces, 2).

    A point ``r`` with ``normals[f] @ r >= d`` for some ``f`` satisfies ``||r|| >= d``: the polygon
    with these normals and offset ``d`` circumscribes the disc of radius ``d`` (the sound direction for
    robot-robot separation).
    """
    if n_faces < 3:
        raise GeometryError(f"a separation polygon needs at least 3 faces, got {n_faces}")
    ang = phase + 2 * np.pi * np.arange(n_faces) / n_faces
    return np.stack([np.cos(ang), np.sin(ang)], axis=1)
