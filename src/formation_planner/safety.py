"""Exact safety checks on raw geometry, independent of how a planner formulated its constraints.

Entry points
------------
:func:`check_plan`
    Every segment of a joint plan against the raw obstacles (clearance >= robot radius), the arena,
    and every pair of robots (closest approach between samples >= ``d_min``). Returns the violations.
:func:`trajectory_figures`
    Minimum obstacle clearance and minimum robot-robot distance along recorded trajectories (linear
    between samples), and the number of colliding samples.
:func:`segments_polygon_distance`
    Batched smallest distance between segments and a convex polygon (negative when they cross).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .geometry import ConvexPolygon, signed_distance
from .guide import segments_cross_polygon
from .plan import Plan
from .scenario import Arena

FloatArray = NDArray[np.float64]


def _point_segments_distance(P: FloatArray, A: FloatArray, B: FloatArray) -> FloatArray:
    """Distance from each point P[v] (V, 2) to each segment A[s]-B[s] (S, 2): shape (S, V)."""
    AB = B - A
    L2 = np.maximum(np.sum(AB * AB, axis=1), 1e-18)
    AP = P[None, :, :] - A[:, None, :]
    t = np.clip(np.einsum("svd,sd->sv", AP, AB) / L2[:, None], 0.0, 1.0)
    proj = A[:, None, :] + t[:, :, None] * AB[:, None, :]
    return np.asarray(np.linalg.norm(P[None, :, :] - proj, axis=2))


def segments_polygon_distance(A: FloatArray, B: FloatArray, poly: ConvexPolygon) -> FloatArray:
    """Smallest distance between each segment ``A[s]``–``B[s]`` and ``poly``, shape (S,).

    Exact when positive (the minimum between a segment and a convex polygon is reached at a segment end
    point or a polygon vertex). Segments that enter the polygon get the most negative signed distance
    found among their end points and nine points along the part inside (at most 0).
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.atleast_2d(np.asarray(B, dtype=float))
    sd_ends = np.minimum(signed_distance(A, poly), signed_distance(B, poly))
    d_vert = _point_segments_distance(poly.vertices, A, B).min(axis=1)
    out = np.minimum(sd_ends, d_vert)
    cross = segments_cross_polygon(A, B, poly) | (sd_ends < 0)
    if np.any(cross):
        idx = np.flatnonzero(cross)
        ts = np.linspace(0.0, 1.0, 11)
        pts = A[idx, None, :] + ts[None, :, None] * (B[idx] - A[idx])[:, None, :]
        sd = signed_distance(pts.reshape(-1, 2), poly).reshape(len(idx), len(ts))
        out[idx] = np.minimum(np.minimum(sd.min(axis=1), sd_ends[idx]), 0.0)
    return np.asarray(out)


def segments_origin_distance(R0: FloatArray, R1: FloatArray) -> FloatArray:
    """Smallest norm along each segment ``R0[s]``–``R1[s]`` (S, 2): closest approach of two robots."""
    return np.asarray(_point_segments_distance(np.zeros((1, 2)), R0, R1)[:, 0])


@dataclass(frozen=True)
class Violation:
    """One safety violation of a plan or a trajectory."""

    kind: str  # "obstacle", "arena" or "separation"
    robots: tuple[int, ...]
    step: int
    amount: float  # by how much, m (positive)

    def __str__(self) -> str:
        who = " and ".join(f"robot {r}" for r in self.robots)
        return f"{self.kind}: {who} at step {self.step} by {self.amount * 1000:.1f} mm"


def check_plan(
    plan: Plan,
    radii: Sequence[float] | FloatArray,
    obstacles: Sequence[ConvexPolygon],
    arena: Arena,
    d_min: float,
    tol: float = 1e-6,
    clearance_slack: FloatArray | None = None,
    separation_slack: FloatArray | None = None,
    obstacle_velocities: FloatArray | None = None,
    obstacle_time: float | None = None,
) -> list[Violation]:
    """All violations of ``plan`` against raw geometry (empty list: safe between and at samples).

    Parameters
    ----------
    plan : Plan
    radii : sequence of float, length R
        Robot body radii, m.
    obstacles : sequence of ConvexPolygon
        Raw (not inflated) obstacles.
    arena : Arena
    d_min : float
        Smallest allowed centre distance, m.
    tol : float
        Numerical tolerance, m.
    clearance_slack : ndarray, shape (R, N), optional
        Allowed shortfall of obstacle and arena clearance per robot and segment, m: a robot that
        starts too close (pose noise) cannot fix that at once, only must not make it worse.
    separation_slack : ndarray, shape (R, R, N), optional
        Allowed shortfall of separation per pair and segment, m.
    obstacle_velocities : ndarray, shape (P, 2), optional
        Constant velocities of the obstacles, m/s; ``obstacles`` are then where they are at
        ``obstacle_time`` (s, default the plan's start). Each segment is checked in the obstacle's own
        frame, where the relative motion is linear between samples: exact, like the static case.
    """
    P = plan.states[:, :, :2]
    R, N1, _ = P.shape
    rad = np.asarray(radii, dtype=float)
    cs = np.zeros((R, N1 - 1)) if clearance_slack is None else np.asarray(clearance_slack, dtype=float)
    ss = np.zeros((R, R, N1 - 1)) if separation_slack is None else np.asarray(separation_slack, dtype=float)
    out: list[Violation] = []
    A = P[:, :-1].reshape(-1, 2)
    B = P[:, 1:].reshape(-1, 2)
    ridx = np.repeat(np.arange(R), N1 - 1)
    kidx = np.tile(np.arange(N1 - 1), R)
    allow = rad[ridx] - tol - cs.reshape(-1)
    vel = None if obstacle_velocities is None else np.asarray(obstacle_velocities, dtype=float).reshape(-1, 2)
    tau = plan.times - (plan.t0 if obstacle_time is None else obstacle_time)  # (N+1,)
    for o, poly in enumerate(obstacles):
        if vel is not None and np.any(vel[o] != 0.0):
            shift = tau[:, None] * vel[o][None, :]  # (N+1, 2): the obstacle's motion
            Ao = (P[:, :-1] - shift[None, :-1]).reshape(-1, 2)
            Bo = (P[:, 1:] - shift[None, 1:]).reshape(-1, 2)
            d = segments_polygon_distance(Ao, Bo, poly)
        else:
            d = segments_polygon_distance(A, B, poly)
        bad = np.flatnonzero(d < allow)
        for s in bad[:5]:
            out.append(Violation("obstacle", (int(ridx[s]),), int(kidx[s]), float(rad[ridx[s]] - d[s])))
    lo = np.array([arena.x_min, arena.y_min])
    hi = np.array([arena.x_max, arena.y_max])
    inside = np.minimum(P - lo, hi - P).min(axis=2)  # (R, N+1)
    for r in range(R):
        bad_k = np.flatnonzero(inside[r, 1:] < rad[r] - tol - cs[r])
        for k in bad_k[:3]:
            out.append(Violation("arena", (r,), int(k + 1), float(rad[r] - inside[r, k + 1])))
    for i in range(R):
        for j in range(i + 1, R):
            rel = P[i] - P[j]
            d = segments_origin_distance(rel[:-1], rel[1:])
            allow_p = d_min - tol - ss[i, j]
            bad = np.flatnonzero(d < allow_p)
            for k in bad[:3]:
                out.append(Violation("separation", (i, j), int(k), float(d_min - d[k])))
    return out


@dataclass(frozen=True)
class TrajectoryFigures:
    """Safety figures of recorded trajectories (linear between samples)."""

    min_obstacle_clearance_m: float  # smallest body-to-obstacle distance (negative: inside)
    min_robot_distance_m: float  # smallest centre distance between two robots (inf for one robot)
    obstacle_collisions: int  # samples where a body is inside an obstacle by more than tol
    robot_collisions: int  # samples where two robots are closer than d_min by more than tol
    arena_exits: int  # samples where a body leaves the arena by more than tol

    @property
    def collisions(self) -> int:
        return self.obstacle_collisions + self.robot_collisions


def trajectory_figures(
    times: FloatArray,
    positions: FloatArray,
    radii: Sequence[float] | FloatArray,
    obstacles: Sequence[ConvexPolygon],
    arena: Arena,
    d_min: float,
    tol: float = 1e-3,
    obstacle_velocities: FloatArray | None = None,
    obstacle_intervals: Sequence[tuple[float, float]] | None = None,
) -> TrajectoryFigures:
    """Figures for trajectories sampled on a common time base.

    Parameters
    ----------
    times : ndarray, shape (T,)
    positions : ndarray, shape (R, T, 2)
    obstacle_velocities : ndarray, shape (P, 2), optional
        Constant velocities of the obstacles, m/s (``obstacles`` are where they are at time 0).
    obstacle_intervals : sequence of (appears, disappears), optional
        When each obstacle exists, s: samples outside do not count.
    """
    P = np.asarray(positions, dtype=float)
    R, T, _ = P.shape
    rad = np.asarray(radii, dtype=float)
    min_clear = np.inf
    obs_coll = 0
    tt = np.asarray(times, dtype=float)
    vel = None if obstacle_velocities is None else np.asarray(obstacle_velocities, dtype=float).reshape(-1, 2)
    for r in range(R):
        for o, poly in enumerate(obstacles):
            Q = P[r] if vel is None else P[r] - tt[:, None] * vel[o][None, :]  # the obstacle's frame
            if T > 1:
                d = segments_polygon_distance(Q[:-1], Q[1:], poly) - rad[r]
                if obstacle_intervals is not None:
                    a, b = obstacle_intervals[o]
                    d = d[(tt[1:] > a) & (tt[:-1] < b)]
            else:
                d = signed_distance(Q, poly) - rad[r]
            if d.size:
                min_clear = min(min_clear, float(d.min()))
                obs_coll += int(np.sum(d < -tol))
    lo = np.array([arena.x_min, arena.y_min])
    hi = np.array([arena.x_max, arena.y_max])
    inside = np.minimum(P - lo, hi - P).min(axis=2) - rad[:, None]
    arena_exits = int(np.sum(inside < -tol))
    min_pair = np.inf
    pair_coll = 0
    for i in range(R):
        for j in range(i + 1, R):
            rel = P[i] - P[j]
            d = segments_origin_distance(rel[:-1], rel[1:]) if T > 1 else np.linalg.norm(rel, axis=1)
            min_pair = min(min_pair, float(d.min()))
            pair_coll += int(np.sum(d < d_min - tol))
    return TrajectoryFigures(float(min_clear), float(min_pair), obs_coll, pair_coll, arena_exits)
