"""Figures of a run recomputed from its raw trajectories: the benchmark's and the sweep's judge.

Every figure that a benchmark table or the reliability sweep shows comes from here, computed from
the sampled poses of a ``report.json`` (or the same arrays) and the scenario geometry it lists,
never from a planner's own summary or verification. The geometry is this module's own (an obstacle
is a list of vertices, oriented here), so a bug in the planners' geometry cannot hide a collision.

Between two samples every robot moves on a straight line at constant speed (the samples share one
time base), so the minimum clearances below are exact for that piecewise-linear motion, not sampled.

Entry points
------------
:func:`segment_obstacle_clearance`
    Smallest signed distance between segments and a convex polygon (negative: penetration depth).
:func:`min_obstacle_clearance`
    Smallest body-to-obstacle clearance over a run, m (negative: a body inside an obstacle).
:func:`min_pair_distance`
    Smallest centre distance between two robots over a run, m.
:func:`arrival_time`
    First sample time at which every robot is within the goal tolerance, s.
:func:`formation_error`
    Mean distance of the followers from leader position + formation offset, m.
:func:`judge_collisions`
    The collision rule of the sweep (a body inside an obstacle by more than 5 mm, or a pair closer
    than ``d_min`` - 10 mm), as a :class:`CollisionJudgement`.
:func:`percentiles`, :func:`status_fractions`
    Median / p95 / max of timings; fraction of replans per status value (any value, known or not).
:func:`report_figures`
    All of the above for one ``report.json`` mapping, as a :class:`RunFigures`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .exceptions import ProblemDefinitionError

FloatArray = NDArray[np.float64]

#: A body may enter an obstacle by at most this much before the sweep calls it a collision, m.
BODY_TOLERANCE_M = 0.005
#: Two robots may come this much closer than ``d_min`` before the sweep calls it a collision, m.
PAIR_TOLERANCE_M = 0.010


def _ccw_edges(vertices: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Vertices (K, 2) in counter-clockwise order, outward unit normals (K, 2) and offsets (K,) of a
    convex polygon: a point ``p`` is inside when ``normals @ p < offsets`` for every edge."""
    V = np.asarray(vertices, dtype=float)
    if V.ndim != 2 or V.shape[1] != 2 or len(V) < 3:
        raise ProblemDefinitionError(f"an obstacle needs (K >= 3, 2) vertices, got shape {V.shape}")
    nxt = np.roll(V, -1, axis=0)
    area2 = float(np.sum(V[:, 0] * nxt[:, 1] - nxt[:, 0] * V[:, 1]))
    if area2 < 0:
        V = V[::-1].copy()
        nxt = np.roll(V, -1, axis=0)
    E = nxt - V
    L = np.linalg.norm(E, axis=1)
    if np.any(L < 1e-12):
        raise ProblemDefinitionError("an obstacle has two equal consecutive vertices")
    normals = np.stack([E[:, 1], -E[:, 0]], axis=1) / L[:, None]  # right of a CCW edge: outward
    offsets = np.einsum("kd,kd->k", normals, V)
    return V, normals, offsets


def _point_segment_distance(P: FloatArray, A: FloatArray, B: FloatArray) -> FloatArray:
    """Distance from points P (..., 2) to segments A-B (..., 2), broadcast."""
    D = B - A
    L2 = np.sum(D * D, axis=-1)
    t = np.where(L2 > 1e-18, np.sum((P - A) * D, axis=-1) / np.where(L2 > 1e-18, L2, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    return np.asarray(np.linalg.norm(P - (A + t[..., None] * D), axis=-1))


def segment_obstacle_clearance(A: ArrayLike, B: ArrayLike, vertices: ArrayLike) -> FloatArray:
    """Smallest signed distance between each segment ``A[s]``–``B[s]`` and a convex polygon, shape (S,).

    Positive: the segment stays outside, by this much. Negative: the segment enters the polygon, and
    the value is minus the deepest point's distance to the boundary. Both are exact.

    Parameters
    ----------
    A, B : array_like, shape (S, 2)
        Segment end points, m (``A == B`` for a single point).
    vertices : array_like, shape (K, 2)
        The polygon's vertices in either orientation, m.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.atleast_2d(np.asarray(B, dtype=float))
    V, n, c = _ccw_edges(vertices)
    K = len(V)
    # Depth inside edge k along the segment: a_k + b_k t (the depth of a convex polygon is the
    # smallest of these; it is concave in t, so its maximum is at t = 0, t = 1 or where two cross).
    a = c[None, :] - A @ n.T  # (S, K)
    b = -(B - A) @ n.T
    ii, jj = np.triu_indices(K, 1)
    den = b[:, ii] - b[:, jj]
    with np.errstate(divide="ignore", invalid="ignore"):
        tc = np.where(np.abs(den) > 1e-15, (a[:, jj] - a[:, ii]) / den, 0.0)
    ts = np.concatenate([np.zeros((len(A), 1)), np.ones((len(A), 1)), np.clip(tc, 0.0, 1.0)], axis=1)
    depth = (a[:, None, :] + b[:, None, :] * ts[:, :, None]).min(axis=2).max(axis=1)  # (S,)
    # Outside: the distance between the segment and the polygon's edges (4 point-segment distances).
    E0, E1 = V, np.roll(V, -1, axis=0)
    d = np.minimum(
        np.minimum(
            _point_segment_distance(A[:, None, :], E0[None], E1[None]),
            _point_segment_distance(B[:, None, :], E0[None], E1[None]),
        ),
        np.minimum(
            _point_segment_distance(E0[None], A[:, None, :], B[:, None, :]),
            _point_segment_distance(E1[None], A[:, None, :], B[:, None, :]),
        ),
    ).min(axis=1)
    return np.asarray(np.where(depth > 0, -depth, d))


def _positions(positions: ArrayLike) -> FloatArray:
    P = np.asarray(positions, dtype=float)
    if P.ndim != 3 or P.shape[2] < 2 or P.shape[1] < 1:
        raise ProblemDefinitionError(f"positions must have shape (R, T >= 1, 2 or 3), got {P.shape}")
    return np.asarray(P[:, :, :2])


def _segments(P: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Per-robot segments between consecutive samples: (R, S, 2) each; one degenerate for T == 1."""
    if P.shape[1] == 1:
        return P, P
    return P[:, :-1], P[:, 1:]


@dataclass(frozen=True)
class ObstacleTrack:
    """How an obstacle of a report moves: constant ``velocity`` (m/s; its vertices are where it is at
    time 0) while ``appears <= t < disappears`` (s); the report's ``obstacle_motion`` entry."""

    velocity: tuple[float, float] = (0.0, 0.0)
    appears: float = 0.0
    disappears: float = math.inf


def obstacle_clearances(
    positions: ArrayLike,
    radii: Sequence[float] | FloatArray,
    obstacles: Sequence[ArrayLike],
    times: ArrayLike | None = None,
    motion: Sequence[ObstacleTrack] | None = None,
) -> FloatArray:
    """Body-to-obstacle clearance per robot and segment (smallest over obstacles), shape (R, S), m.

    ``inf`` where there are no obstacles. With ``motion`` (one per obstacle) and the sample ``times``
    (T,), each obstacle is where it truly is at every instant: a segment is measured in the obstacle's
    own frame (where both ends move linearly, so the distance is exact), and only while the obstacle
    exists during it.
    """
    P = _positions(positions)
    A, B = _segments(P)
    R, S, _ = A.shape
    rad = np.asarray(radii, dtype=float).reshape(R)
    out = np.full((R, S), np.inf)
    if motion is not None and times is None:
        raise ProblemDefinitionError("obstacle motion needs the sample times")
    t = None if times is None else np.asarray(times, dtype=float).reshape(-1)
    for k, poly in enumerate(obstacles):
        Ak, Bk = A, B
        live = np.ones(S, dtype=bool)
        if motion is not None and t is not None:
            m = motion[k]
            v = np.asarray(m.velocity, dtype=float)
            ta, tb = (t[:-1], t[1:]) if len(t) > 1 else (t, t)
            live = (tb >= m.appears) & (ta < m.disappears)
            # the part of each segment during which the obstacle exists (exact at its appearance)
            span = np.maximum(tb - ta, 1e-12)
            s0 = np.clip((m.appears - ta) / span, 0.0, 1.0)
            s1 = np.clip((min(m.disappears, 1e300) - ta) / span, 0.0, 1.0)
            A0 = A + s0[None, :, None] * (B - A)
            B0 = A + s1[None, :, None] * (B - A)
            Ak = A0 - (ta + s0 * (tb - ta))[None, :, None] * v[None, None, :]
            Bk = B0 - (ta + s1 * (tb - ta))[None, :, None] * v[None, None, :]
        d = segment_obstacle_clearance(Ak.reshape(-1, 2), Bk.reshape(-1, 2), poly).reshape(R, S)
        out = np.minimum(out, np.where(live[None, :], d - rad[:, None], np.inf))
    return out


def min_obstacle_clearance(
    positions: ArrayLike,
    radii: Sequence[float] | FloatArray,
    obstacles: Sequence[ArrayLike],
    times: ArrayLike | None = None,
    motion: Sequence[ObstacleTrack] | None = None,
) -> float:
    """Smallest distance between a robot body and an obstacle over the run, m (negative: inside;
    ``inf`` without obstacles).

    Parameters
    ----------
    positions : array_like, shape (R, T, 2) or (R, T, 3)
        Sampled poses on a common time base (a heading column is ignored).
    radii : sequence of float, length R
        Body radii, m.
    obstacles : sequence of array_like (K, 2)
        Obstacle vertices, m.
    times, motion : optional
        Sample times (T,) and each obstacle's :class:`ObstacleTrack` (see :func:`obstacle_clearances`).
    """
    c = obstacle_clearances(positions, radii, obstacles, times, motion)
    return float(c.min()) if c.size else math.inf


def pair_distances(positions: ArrayLike) -> dict[tuple[int, int], FloatArray]:
    """Closest approach of each pair of robots per segment between samples: ``{(i, j): (S,)}``, m."""
    P = _positions(positions)
    A, B = _segments(P)
    R = P.shape[0]
    out: dict[tuple[int, int], FloatArray] = {}
    for i in range(R):
        for j in range(i + 1, R):
            r0, r1 = A[i] - A[j], B[i] - B[j]
            out[(i, j)] = _point_segment_distance(np.zeros_like(r0), r0, r1)
    return out


def min_pair_distance(positions: ArrayLike) -> float:
    """Smallest centre distance between two robots over the run, m (``inf`` for one robot)."""
    d = pair_distances(positions)
    return min((float(v.min()) for v in d.values()), default=math.inf)


def arrival_time(times: ArrayLike, positions: ArrayLike, goals: ArrayLike, tolerance: float) -> float | None:
    """First sample time at which every robot is closer than ``tolerance`` to its goal, s (None: never).

    Parameters
    ----------
    times : array_like, shape (T,)
    positions : array_like, shape (R, T, 2 or 3)
    goals : array_like, shape (R, 2)
    tolerance : float
        Goal tolerance, m (the simulator's ``goal_tolerance``).
    """
    t = np.asarray(times, dtype=float)
    P = _positions(positions)
    G = np.asarray(goals, dtype=float).reshape(P.shape[0], 2)
    if len(t) != P.shape[1]:
        raise ProblemDefinitionError(f"times has {len(t)} samples, positions {P.shape[1]}")
    at = np.all(np.linalg.norm(P - G[:, None, :], axis=2) < tolerance, axis=0)
    k = np.flatnonzero(at)
    return float(t[k[0]]) if len(k) else None


def formation_error(
    times: ArrayLike, positions: ArrayLike, leader: int, offsets: Mapping[int, Sequence[float]]
) -> float | None:
    """Mean distance of the followers from leader position + formation offset over the run, m.

    ``e_f(t) = || p_f(t) - (p_leader(t) + r_f) ||`` for every follower ``f`` with a world-frame offset
    ``r_f``; the result is the time average of ``e_f`` over the run (trapezoidal, so uneven sample
    spacing counts by duration), averaged over the followers. None when there is no follower; the
    value at the single sample when the run has one.

    Parameters
    ----------
    times : array_like, shape (T,)
    positions : array_like, shape (R, T, 2 or 3)
    leader : int
        Index of the leader.
    offsets : mapping of int to (dx, dy)
        Follower index to its desired position relative to the leader, m.
    """
    t = np.asarray(times, dtype=float)
    P = _positions(positions)
    if len(t) != P.shape[1]:
        raise ProblemDefinitionError(f"times has {len(t)} samples, positions {P.shape[1]}")
    followers = [f for f in offsets if f != leader]
    if not followers:
        return None
    per: list[float] = []
    for f in followers:
        r = np.asarray(offsets[f], dtype=float).reshape(2)
        e = np.linalg.norm(P[f] - (P[leader] + r), axis=1)
        span = float(t[-1] - t[0])
        if len(t) == 1 or span <= 0:
            per.append(float(e.mean()))
        else:
            per.append(float(np.sum(0.5 * (e[1:] + e[:-1]) * np.diff(t)) / span))
    return float(np.mean(per))


@dataclass(frozen=True)
class CollisionJudgement:
    """The sweep's collision verdict on a run.

    Attributes
    ----------
    obstacle_segments : int
        Robot-segments whose body enters an obstacle by more than ``body_tolerance``.
    pair_segments : int
        Pair-segments closer than ``d_min - pair_tolerance``.
    worst_obstacle_depth_m : float
        Deepest entry of a body into an obstacle, m (0 when none entered).
    worst_pair_shortfall_m : float
        Largest shortfall of a pair below ``d_min``, m (0 when none came closer than ``d_min``).
    """

    obstacle_segments: int
    pair_segments: int
    worst_obstacle_depth_m: float
    worst_pair_shortfall_m: float
    body_tolerance: float = BODY_TOLERANCE_M
    pair_tolerance: float = PAIR_TOLERANCE_M

    @property
    def collided(self) -> bool:
        return self.obstacle_segments > 0 or self.pair_segments > 0

    def describe(self) -> str:
        """One line: what collided and by how much (empty when nothing did)."""
        parts = []
        if self.obstacle_segments:
            parts.append(f"a body entered an obstacle by {self.worst_obstacle_depth_m * 1e3:.1f} mm")
        if self.pair_segments:
            parts.append(f"a pair came {self.worst_pair_shortfall_m * 1e3:.1f} mm inside d_min")
        return "; ".join(parts)


def judge_collisions(
    positions: ArrayLike,
    radii: Sequence[float] | FloatArray,
    obstacles: Sequence[ArrayLike],
    d_min: float,
    body_tolerance: float = BODY_TOLERANCE_M,
    pair_tolerance: float = PAIR_TOLERANCE_M,
    times: ArrayLike | None = None,
    motion: Sequence[ObstacleTrack] | None = None,
) -> CollisionJudgement:
    """Judge a run's collisions from its raw trajectories.

    A collision is a body inside an obstacle by more than ``body_tolerance`` (5 mm), or two robot
    centres closer than ``d_min - pair_tolerance`` (10 mm), anywhere along the piecewise-linear
    motion between samples (the rule of the acceptance checks' ``check_report``); moving and
    appearing obstacles where they truly are (``times``, ``motion``: :func:`obstacle_clearances`).
    """
    c = obstacle_clearances(positions, radii, obstacles, times, motion)
    obs = int(np.sum(c < -body_tolerance))
    depth = max(0.0, -float(c.min())) if c.size and np.isfinite(c).any() else 0.0
    pair = 0
    short = 0.0
    for d in pair_distances(positions).values():
        pair += int(np.sum(d < d_min - pair_tolerance))
        short = max(short, d_min - float(d.min()))
    return CollisionJudgement(obs, pair, depth, max(0.0, short), body_tolerance, pair_tolerance)


def percentiles(values: Sequence[float] | FloatArray) -> dict[str, float | None]:
    """``{"median", "p95", "max", "mean"}`` of ``values`` (each None when there are none)."""
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return {"median": None, "p95": None, "max": None, "mean": None}
    return {
        "median": float(np.median(v)),
        "p95": float(np.percentile(v, 95)),
        "max": float(v.max()),
        "mean": float(v.mean()),
    }


def status_fractions(statuses: Sequence[str]) -> dict[str, float]:
    """Fraction of replans per status value, for every value that occurs (unknown values included)."""
    n = len(statuses)
    out: dict[str, float] = {}
    for s in statuses:
        out[s] = out.get(s, 0.0) + 1.0
    return {k: v / n for k, v in sorted(out.items())} if n else {}


@dataclass(frozen=True)
class RunFigures:
    """What a benchmark row or a sweep run shows, recomputed from a report's raw trajectories."""

    reached: bool
    arrival_s: float | None  # s, None when not every robot arrived
    t_end_s: float
    min_obstacle_clearance_m: float | None  # None without obstacles
    min_robot_distance_m: float | None  # None for one robot
    formation_error_m: float | None  # None without followers
    compute_ms: dict[str, float | None]  # per control step (replan): median, p95, max, mean
    replans: int
    status_counts: dict[str, int]
    status_fractions: dict[str, float]
    collision: CollisionJudgement
    final_goal_error_m: float
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def collided(self) -> bool:
        return self.collision.collided

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON values (rounded: mm for lengths, 0.01 ms for timings)."""
        d = asdict(self)
        d["collided"] = self.collided
        d["collision"]["describe"] = self.collision.describe()
        return _rounded(d)


def _rounded(v: Any) -> Any:
    if isinstance(v, float):
        return round(v, 5) if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: _rounded(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_rounded(x) for x in v]
    return v


def report_motion(report: Mapping[str, Any], n_obstacles: int) -> list[ObstacleTrack] | None:
    """The obstacles' motion of a report (its ``obstacle_motion``: ``velocity``, ``appears``,
    ``disappears`` (null: never)), or None when every obstacle is static and always there."""
    raw = report.get("obstacle_motion")
    if not raw:
        return None
    if len(raw) != n_obstacles:
        raise ProblemDefinitionError(
            f"report has {n_obstacles} obstacles but {len(raw)} obstacle_motion entries"
        )
    out = []
    for m in raw:
        v = m.get("velocity") or [0.0, 0.0]
        gone = m.get("disappears")
        out.append(
            ObstacleTrack(
                (float(v[0]), float(v[1])),
                float(m.get("appears") or 0.0),
                math.inf if gone is None else float(gone),
            )
        )
    if all(o == ObstacleTrack() for o in out):
        return None
    return out


def report_figures(report: Mapping[str, Any], goal_tolerance: float) -> RunFigures:
    """All figures of a run from its ``report.json`` mapping (trajectories, radii, goals, obstacles,
    ``d_min``, formation and replans), ignoring its ``summary``.

    Parameters
    ----------
    report : mapping
        As written by :func:`formation_planner.sim.report_dict` (or the ORCA baseline's report).
    goal_tolerance : float
        The simulator's goal tolerance, m (a report does not record it).

    Raises
    ------
    ProblemDefinitionError
        When the robots' trajectories are missing or do not share one time base.
    """
    robots = report.get("robots") or []
    if not robots:
        raise ProblemDefinitionError("report has no robots")
    trajs = [np.asarray(r.get("trajectory") or [], dtype=float) for r in robots]
    if any(t.ndim != 2 or t.shape[0] == 0 or t.shape[1] < 3 for t in trajs):
        raise ProblemDefinitionError("every robot needs a trajectory of [t, x, y, ...] rows")
    times = trajs[0][:, 0]
    for r, t in zip(robots, trajs, strict=True):
        if t.shape[0] != len(times) or not np.allclose(t[:, 0], times):
            raise ProblemDefinitionError(f"robot {r.get('id')} is not sampled on the common time base")
    P = np.stack([t[:, 1:3] for t in trajs])
    radii = np.array([float(r["radius"]) for r in robots])
    goals = np.array([r["goal"][:2] for r in robots], dtype=float)
    obstacles = [np.asarray(o, dtype=float) for o in report.get("obstacles") or []]
    d_min = float(report["d_min"])
    ids = [str(r["id"]) for r in robots]
    form = report.get("formation") or {}
    leader_id = form.get("leader")
    offsets = {ids.index(k): v for k, v in (form.get("offsets") or {}).items() if k in ids and k != leader_id}
    ferr = formation_error(times, P, ids.index(leader_id), offsets) if leader_id in ids else None
    replans = report.get("replans") or []
    statuses = [str(r.get("status")) for r in replans]
    counts: dict[str, int] = {}
    for s in statuses:
        counts[s] = counts.get(s, 0) + 1
    motion = report_motion(report, len(obstacles))
    clear = min_obstacle_clearance(P, radii, obstacles, times, motion)
    pair = min_pair_distance(P)
    arr = arrival_time(times, P, goals, goal_tolerance)
    return RunFigures(
        reached=arr is not None,
        arrival_s=arr,
        t_end_s=float(times[-1]),
        min_obstacle_clearance_m=clear if math.isfinite(clear) else None,
        min_robot_distance_m=pair if math.isfinite(pair) else None,
        formation_error_m=ferr,
        compute_ms=percentiles([float(r["solve_ms"]) for r in replans]),
        replans=len(replans),
        status_counts=dict(sorted(counts.items())),
        status_fractions=status_fractions(statuses),
        collision=judge_collisions(P, radii, obstacles, d_min, times=times, motion=motion),
        final_goal_error_m=float(np.linalg.norm(P[:, -1] - goals, axis=1).max()),
    )
