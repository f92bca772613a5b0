"""The reactive mode: a safe, always-available joint plan along the shortest-path guidance.

When an optimiser has no verified answer in time, the robots must still make safe progress rather
than hold. :func:`solve_reactive` rolls a prioritised, sampled unicycle controller forward over a
short horizon for all robots together; every step it keeps is checked on the raw geometry (segments
against obstacles and walls, pairwise closest approach between samples), so the plan passes the
planners' verification by construction, and stopping is always among the choices. The same plan is
also a linearisation point (nominal) for the optimisers whose every disjunction is feasible.

Entry points
------------
:class:`ReactiveSettings`
    Candidate grid, carrot distance, weights, the keep-right rule (typed; ``planner.reactive`` in a
    scenario).
:class:`ReactiveProblem`
    Poses, guidance paths, clearances, limits and the priority order of one replan.
:func:`solve_reactive`
    ``-> ReactiveResult``: states (R, N+1, 3) and inputs (R, N, 2) on the plan grid.

Method (our design; the seed has no reactive mode)
-------------------------------------------------
At each step of ``dt`` every robot, in priority order, evaluates a grid of constant inputs
``(v, omega)`` held over the step (the planner's discretisation, so the plan's samples are what its
inputs give). A candidate is *safe* when its segment keeps the required clearance from every obstacle
and wall, and its motion relative to every robot that already chose (their chosen segment) or has
not chosen yet (its current position) keeps the required pair distance. Stopping is always safe:
each robot's choice assumed the later ones stay where they are. Among the safe candidates the robot
takes the one closest to its *carrot* (the point ``lookahead`` ahead of its projection on its
shortest path to the goal), with a penalty on coming near other robots and a bias to the right of its
direction of travel, so that two robots meeting head-on both swerve right and pass (a keep-right
rule, as in road traffic), and a ring of robots swapping places circulates instead of jamming. A robot
that a robot ahead keeps from progressing turns its carrot to the right (``keep_right`` rad) until it
is past.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from jetbot_driver.barrier import PolygonSet

from .dynamics import euler_step, midpoint_step, wrap
from .geometry import ConvexPolygon
from .scenario import Arena
from .settings import ReactiveSettings

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class ReactiveProblem:
    """One replan of the reactive mode.

    Attributes
    ----------
    x0 : ndarray, shape (R, 3)
        Current poses (x, y, theta), m and rad.
    dt : float
        Plan step, s.
    horizon : int
        Steps of the returned plan (the reactive part covers at most ``settings.horizon`` seconds).
    paths : tuple of ndarray, each shape (M_r, 2)
        Each robot's shortest obstacle-free path from (about) ``x0`` to its goal.
    goals : ndarray, shape (R, 2)
    radii : ndarray, shape (R,)
    obstacles : tuple of ConvexPolygon
        Raw obstacles, where they are at the plan's start.
    obstacle_velocities : ndarray, shape (P, 2), optional
        Their constant velocities, m/s (default: static).
    arena : Arena
    obstacle_clearance : ndarray, shape (R, P)
        Smallest allowed distance between robot r's centre and obstacle p along any segment, m.
    wall_clearance : ndarray, shape (R,)
        Smallest allowed distance of robot r's centre from the walls, m.
    pair_distance : ndarray, shape (R, R)
        Smallest allowed centre distance of each pair along any segment, m.
    v_min, v_max, omega_max : float
        Input limits, m/s and rad/s.
    priority : ndarray of int, shape (R,)
        Robot indices, first chooser first.
    midpoint : bool
        Midpoint (else Euler) steps: the planner's discretisation.
    """

    x0: FloatArray
    dt: float
    horizon: int
    paths: tuple[FloatArray, ...]
    goals: FloatArray
    radii: FloatArray
    obstacles: tuple[ConvexPolygon, ...]
    obstacle_velocities: FloatArray | None
    arena: Arena
    obstacle_clearance: FloatArray
    wall_clearance: FloatArray
    pair_distance: FloatArray
    v_min: float
    v_max: float
    omega_max: float
    priority: IntArray
    midpoint: bool = False


@dataclass(frozen=True, eq=False)
class ReactiveResult:
    """A reactive plan.

    Attributes
    ----------
    states : ndarray, shape (R, N+1, 3)
    inputs : ndarray, shape (R, N, 2)
    stopped : ndarray of bool, shape (R, N)
        Steps at which a robot short of its carrot had no safe move but stopping.
    blocked : ndarray of bool, shape (R,)
        Robots that a robot ahead kept from progressing at the first step.
    """

    states: FloatArray
    inputs: FloatArray
    stopped: NDArray[np.bool_]
    blocked: NDArray[np.bool_]


def _origin_distance(R0: FloatArray, R1: FloatArray) -> FloatArray:
    """Smallest norm along each segment ``R0``-``R1`` (..., 2): the closest approach of two bodies
    moving linearly relative to each other."""
    d = R1 - R0
    L2 = np.maximum(np.sum(d * d, axis=-1), 1e-18)
    t = np.clip(-np.sum(R0 * d, axis=-1) / L2, 0.0, 1.0)
    c = R0 + t[..., None] * d
    return np.asarray(np.sqrt(np.sum(c * c, axis=-1)))


class _Paths:
    """Every robot's guidance polyline, padded to a common number of vertices, for batched carrots."""

    def __init__(self, paths: tuple[FloatArray, ...]) -> None:
        ps = [np.asarray(p, dtype=float).reshape(-1, 2) for p in paths]
        M = max(max(len(p) for p in ps), 2)
        R = len(ps)
        self.V = np.zeros((R, M, 2))
        for r, p in enumerate(ps):
            self.V[r, : len(p)] = p
            self.V[r, len(p) :] = p[-1]
        seg = np.linalg.norm(np.diff(self.V, axis=1), axis=2)  # (R, M-1), zero for padding
        self.cum = np.concatenate([np.zeros((R, 1)), np.cumsum(seg, axis=1)], axis=1)  # (R, M)
        self.E = np.diff(self.V, axis=1)  # (R, M-1, 2)
        self.L2 = np.maximum(np.sum(self.E * self.E, axis=2), 1e-18)
        self.length = self.cum[:, -1]

    def carrots(self, P: FloatArray, lookahead: float) -> tuple[FloatArray, FloatArray]:
        """For positions ``P`` (R, 2): the points ``lookahead`` beyond each projection on its path
        (R, 2), and the path length left from the projection (R,), m."""
        R = len(P)
        AP = P[:, None, :] - self.V[:, :-1]  # (R, S, 2)
        t = np.clip(np.sum(AP * self.E, axis=2) / self.L2, 0.0, 1.0)
        proj = self.V[:, :-1] + t[..., None] * self.E
        k = np.argmin(np.sum((proj - P[:, None, :]) ** 2, axis=2), axis=1)
        ar = np.arange(R)
        s = self.cum[ar, k] + t[ar, k] * np.sqrt(self.L2[ar, k])
        target = np.minimum(s + lookahead, self.length)
        # the segment holding the target arc length (zero-length padding never wins)
        j = np.clip(np.sum(self.cum[:, 1:] < target[:, None], axis=1), 0, self.E.shape[1] - 1)
        f = np.clip((target - self.cum[ar, j]) / np.sqrt(self.L2[ar, j]), 0.0, 1.0)
        pts = self.V[ar, j] + f[:, None] * self.E[ar, j]
        return np.asarray(pts), np.asarray(self.length - s)


def segment_clearance_bound(
    sd_a: FloatArray,
    grad_a: FloatArray,
    A: FloatArray,
    B: FloatArray,
    polygons: PolygonSet,
    cols: IntArray | None = None,
    shift_a: FloatArray | None = None,
    shift_b: FloatArray | None = None,
) -> FloatArray:
    """A lower bound on the signed distance to each convex polygon along segments ``A``-``B`` (n, 2).

    The signed distance of a convex set is convex along a line, so it lies above its tangents at both
    ends; the bound is the lowest point of the larger of the two tangents (exact when the distance is
    monotone along the segment, within ``|B - A|^2 / (8 r)`` near a corner of radius ``r`` otherwise).
    ``sd_a`` (n, P) and ``grad_a`` (n, P, 2) are the distances and gradients at ``A`` (of the polygons
    ``cols`` only, when given). A polygon that moves by ``shift_a`` at ``A``'s time and ``shift_b`` at
    ``B``'s (each (P, 2)) is judged in its own frame, where the relative motion is linear. Returns (n, P).
    """
    sd_b, grad_b = polygons.distance(B, cols, shift_b)
    d = np.repeat((B - A)[:, None, :], sd_b.shape[1], axis=1)
    if shift_a is not None and shift_b is not None:
        d = d - (shift_b - shift_a)[None, :, :]
    g0 = np.sum(grad_a * d, axis=2)
    g1 = np.sum(grad_b * d, axis=2)
    low = np.minimum(sd_a, sd_b)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.clip((sd_b - g1 - sd_a) / (g0 - g1), 0.0, 1.0)
    cross = sd_a + g0 * t
    mid = (g0 < 0) & (g1 > 0)
    return np.asarray(np.where(mid, np.minimum(low, cross), low))


def _route_blocked(x: FloatArray, carrots: FloatArray, pair: FloatArray, reach: float) -> NDArray[np.bool_]:
    """Robots whose straight route to their carrot, extended by ``reach`` (m), passes within the pair
    distance (plus 2 cm) of another robot ahead of them: a robot in the way."""
    P = x[:, :2]
    d = carrots - P
    L = np.linalg.norm(d, axis=1)
    e = d / np.maximum(L, 1e-9)[:, None]
    ends = P + e * (L + reach)[:, None]
    r0 = P[:, None, :] - P[None, :, :]  # (i, j, 2): i relative to j
    r1 = ends[:, None, :] - P[None, :, :]
    dist = _origin_distance(r0, r1)
    ahead = np.einsum("ijd,id->ij", -r0, e) > 0
    hit = (dist < pair + 0.02) & ahead
    np.fill_diagonal(hit, False)
    return np.asarray(hit.any(axis=1) & (L > 1e-3))


def solve_reactive(problem: ReactiveProblem, settings: ReactiveSettings) -> ReactiveResult:
    """The reactive plan of ``problem`` (see the module docstring)."""
    pb, s = problem, settings
    X0 = np.asarray(pb.x0, dtype=float)
    R, N, dt = len(X0), int(pb.horizon), float(pb.dt)
    Nr = max(1, min(N, round(s.horizon / dt)))
    step = midpoint_step if pb.midpoint else euler_step
    paths = _Paths(pb.paths)
    speeds = np.linspace(pb.v_min, pb.v_max, s.speeds)
    turns = np.linspace(-pb.omega_max, pb.omega_max, s.turn_rates)
    lo = np.array([pb.arena.x_min, pb.arena.y_min])
    hi = np.array([pb.arena.x_max, pb.arena.y_max])
    pset = PolygonSet([o.vertices for o in pb.obstacles])
    vel = None if pb.obstacle_velocities is None else np.asarray(pb.obstacle_velocities, dtype=float)
    states = np.empty((R, N + 1, 3))
    inputs = np.zeros((R, N, 2))
    stopped = np.zeros((R, N), dtype=bool)
    blocked0 = np.zeros(R, dtype=bool)
    states[:, 0] = X0
    order = [int(i) for i in pb.priority]
    fan = np.linspace(-np.pi, np.pi, s.probes, endpoint=False)
    m_all = max(1, round(s.decision_period / dt))  # plan steps per decision (one input held over them)
    k = 0
    while k < Nr:
        m = min(m_all, Nr - k)
        hold = m * dt  # s the decision lasts
        probe_len = max(pb.v_max * hold, 0.03)
        x = states[:, k]
        P = x[:, :2]
        carrots, left = paths.carrots(P, s.lookahead)
        to_c = carrots - P
        dist_c = np.linalg.norm(to_c, axis=1)
        bearing = np.arctan2(to_c[:, 1], to_c[:, 0])
        shifts = None if vel is None else (k * dt * vel, (k + m) * dt * vel)  # obstacles at both ends
        sd_now = pset.distance(P, None, None if shifts is None else shifts[0])
        # 1. where to go: the carrot, turned right while a robot is in the way (keep right)
        blocked = _route_blocked(x, carrots, pb.pair_distance, s.block_reach) & (left > s.arrive)
        if k == 0:
            blocked0 = blocked.copy()
        target = np.where(blocked, bearing - s.keep_right, bearing)
        # 2. a robot whose straight move that way is unsafe aims at its safe descent direction
        heads = np.concatenate([target[:, None], target[:, None] + fan[None, :]], axis=1)  # (R, D)
        D = heads.shape[1]
        A = np.repeat(P[:, None, :], D, axis=1).reshape(-1, 2)
        Bq = A + probe_len * np.stack([np.cos(heads), np.sin(heads)], axis=2).reshape(-1, 2)
        okp = _safe_static(A, Bq, sd_now, pset, pb, lo, hi, x, np.repeat(np.arange(R), D), shifts=shifts)[0]
        okp = okp.reshape(R, D)
        aimpt = P + dist_c[:, None] * np.stack([np.cos(target), np.sin(target)], axis=1)
        score = np.linalg.norm(Bq.reshape(R, D, 2) - aimpt[:, None, :], axis=2)
        score = np.where(okp, score, np.inf)
        best = np.argmin(score, axis=1)
        psi = np.where(okp[:, 0] | ~np.isfinite(score[np.arange(R), best]), target, heads[np.arange(R), best])
        # 3. the desired command: turn towards psi, drive as the heading error allows
        err = wrap(psi - x[:, 2])
        w_des = np.clip(err / hold, -pb.omega_max, pb.omega_max)
        v_des = np.minimum(pb.v_max, dist_c / hold) * np.maximum(np.cos(err), 0.0)
        v_des = np.where(np.abs(err) > s.turn_in_place, 0.0, v_des)
        at_goal = left + dist_c < s.arrive
        v_des = np.where(at_goal, 0.0, v_des)
        w_des = np.where(at_goal, 0.0, w_des)
        # 4. candidates, checked against the obstacles, the walls and every other robot where it is
        V = np.concatenate([np.broadcast_to(speeds, (R, len(speeds))), v_des[:, None]], axis=1)
        W = np.concatenate([np.broadcast_to(turns, (R, len(turns))), w_des[:, None]], axis=1)
        Vc = np.repeat(V, W.shape[1], axis=1)  # (R, C)
        Wc = np.tile(W, (1, V.shape[1]))
        C = Vc.shape[1]
        U = np.stack([Vc, Wc], axis=2)
        sub = [np.repeat(x[:, None, :], C, axis=1)]  # the m steps of each candidate, (R, C, 3) each
        for _ in range(m):
            sub.append(step(sub[-1], U, dt))
        ends = sub[-1]
        # the steps of a held input lie within the sagitta m^2 |v omega| dt^2 / 8 of their chord
        bow = (m * m * np.abs(Vc * Wc) * dt * dt / 8.0 if m > 1 else np.zeros_like(Vc)).reshape(-1)
        A = np.repeat(P[:, None, :], C, axis=1).reshape(-1, 2)
        Be = ends[:, :, :2].reshape(-1, 2)
        ok, gap = _safe_static(
            A, Be, sd_now, pset, pb, lo, hi, x, np.repeat(np.arange(R), C), shifts=shifts, extra=bow
        )
        for mid in sub[1:-1]:  # the walls are a box: every intermediate point inside it too
            Q = mid[:, :, :2].reshape(-1, 2)
            ok &= np.minimum(Q - lo, hi - Q).min(axis=1) >= np.repeat(pb.wall_clearance, C) - 1e-9
        ok = ok.reshape(R, C)
        bow = bow.reshape(R, C)
        cost = ((Vc - v_des[:, None]) / max(pb.v_max - pb.v_min, 1e-9)) ** 2
        cost += s.turn_cost * ((Wc - w_des[:, None]) / pb.omega_max) ** 2
        fwd = np.stack([np.cos(bearing), np.sin(bearing)], axis=1)
        leftv = np.stack([-fwd[:, 1], fwd[:, 0]], axis=1)
        disp = ends[:, :, :2] - P[:, None, :]
        cost += s.right_bias * np.maximum(0.0, np.einsum("rcd,rd->rc", disp, leftv)) / probe_len
        if R > 1:  # penalty on coming near the others (where they are now)
            close = np.maximum(0.0, s.proximity - gap.reshape(R, C, R))
            cost += s.proximity_weight * np.sum(close * close, axis=2) / (s.proximity**2 + 1e-12)
        masked = np.where(ok, cost, np.inf)
        choice = np.argmin(masked, axis=1)
        none = ~np.isfinite(masked[np.arange(R), choice])
        choice[none] = -1
        nxt = np.where(none[:, None], x, ends[np.arange(R), choice])
        # 5. every choice respected the others where they are now; where two chosen moves come too
        # close, the later robot in the priority order chooses again against the earlier's move
        # (stopping is always among its safe choices), in priority order
        if R > 1:
            my_bow = np.where(none, 0.0, bow[np.arange(R), choice])
            rel0 = P[:, None, :] - P[None, :, :]
            rel1 = nxt[:, None, :2] - nxt[None, :, :2]
            need = pb.pair_distance + my_bow[:, None] + my_bow[None, :]
            conflict = _origin_distance(rel0, rel1) < need - 1e-9
            np.fill_diagonal(conflict, False)
            if np.any(conflict):
                rank = np.empty(R, dtype=np.int64)
                rank[np.asarray(order)] = np.arange(R)
                for i in order:
                    earlier = np.flatnonzero(rank < rank[i])
                    if len(earlier) == 0:
                        continue
                    d_now = _origin_distance(P[i] - P[earlier], nxt[i, :2] - nxt[earlier, :2])
                    if np.all(d_now >= need[i, earlier] - 1e-9):
                        continue
                    dmin = _origin_distance(
                        (P[i] - P[earlier])[None], ends[i, :, None, :2] - nxt[earlier][None, :, :2]
                    )
                    req = pb.pair_distance[i, earlier][None, :] + bow[i][:, None] + my_bow[earlier][None, :]
                    oki = ok[i] & np.all(dmin >= req - 1e-9, axis=1)
                    safe = np.flatnonzero(oki)
                    if len(safe) == 0:  # cannot happen when the start is consistent; stop to be sure
                        choice[i] = -1
                        nxt[i] = x[i]
                    else:
                        choice[i] = int(safe[np.argmin(cost[i, safe])])
                        nxt[i] = ends[i, choice[i]]
                    my_bow[i] = 0.0 if choice[i] < 0 else bow[i, choice[i]]
        stay = choice < 0
        u_k = np.where(stay[:, None], 0.0, U[np.arange(R), choice])
        for j in range(m):
            inputs[:, k + j] = u_k
            stopped[:, k + j] = (np.abs(u_k[:, 0]) < 1e-9) & ~at_goal
            states[:, k + j + 1] = np.where(stay[:, None], x, sub[j + 1][np.arange(R), choice])
        k += m
    for kk in range(Nr, N):
        states[:, kk + 1] = states[:, kk]
    return ReactiveResult(states, inputs, stopped, blocked0)


def _safe_static(
    A: FloatArray,
    B: FloatArray,
    sd_now: tuple[FloatArray, FloatArray],
    pset: PolygonSet,
    pb: ReactiveProblem,
    lo: FloatArray,
    hi: FloatArray,
    x: FloatArray,
    robot: IntArray,
    pairs: bool = True,
    shifts: tuple[FloatArray, FloatArray] | None = None,
    extra: FloatArray | None = None,
) -> tuple[NDArray[np.bool_], FloatArray]:
    """Whether segments ``A``-``B`` (n, 2) of robots ``robot`` (n,) keep their obstacle and wall
    clearances, and (with ``pairs``) their pair distances from every other robot where it is now
    (``x`` (R, 3)); ``sd_now`` holds each robot's distances (R, P) and gradients (R, P, 2) at its
    current position; ``extra`` (n,) is more clearance each segment must keep (m: the sagitta of the
    steps it stands for). Also returns each segment's closest approach to each robot beyond the required
    pair distance (n, R), m (``inf`` for the robot itself)."""
    ok = np.ones(len(A), dtype=bool)
    if pset.n:
        sd, g = sd_now
        # only obstacles that a segment this long (and their own motion) could bring within clearance
        reach = float(np.max(np.linalg.norm(B - A, axis=1), initial=0.0))
        if shifts is not None:
            reach = reach + np.linalg.norm(shifts[1] - shifts[0], axis=1)[None, :]
        near = np.flatnonzero(np.any(sd - pb.obstacle_clearance < reach + 1e-6, axis=0))
        if len(near):
            sa = None if shifts is None else shifts[0][near]
            sb = None if shifts is None else shifts[1][near]
            bound = segment_clearance_bound(sd[robot][:, near], g[robot][:, near], A, B, pset, near, sa, sb)
            if extra is not None:
                bound = bound - extra[:, None]
            ok &= np.all(bound >= pb.obstacle_clearance[robot][:, near] - 1e-9, axis=1)
    ok &= np.minimum(B - lo, hi - B).min(axis=1) >= pb.wall_clearance[robot] - 1e-9
    R = len(x)
    gap = np.full((len(A), R), np.inf)
    if pairs and R > 1:
        Pj = x[None, :, :2]
        dj = _origin_distance(A[:, None, :] - Pj, B[:, None, :] - Pj)  # (n, R)
        gap = dj - pb.pair_distance[robot] - (0.0 if extra is None else extra[:, None])
        gap[robot[:, None] == np.arange(R)[None, :]] = np.inf
        ok &= np.all(gap >= -1e-9, axis=1)
    return ok, gap
