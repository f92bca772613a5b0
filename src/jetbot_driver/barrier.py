"""Control-barrier safety filter for unicycle disc robots (pure numpy: what a JetBot can run).

Whatever a planner sent (a new plan, a fallback, a stale plan, a reactive plan) and however well the
robot tracks it, the command that reaches the wheels passes this filter. It runs on the newest poses of
every robot, the obstacle polygons and the arena, in the simulator and in each driver.

Entry points
------------
:class:`BarrierSettings`
    Rates, margins and the reciprocal share (typed, from ``config/`` YAML or ROS parameters).
:class:`BarrierWorld`
    Static (or constant-velocity) obstacle polygons, the arena and ``d_min``.
:class:`Discs`
    The other bodies a robot must keep clear of: robots (cooperative: they run this filter too) and
    foreign bodies (non-cooperative: people, a robot whose driver froze), with their measured velocities.
:func:`filter_commands`
    Batched: the safe ``(v, omega)`` closest to the desired one for each robot, and what bound it.
:func:`polygon_distance`, :class:`PolygonSet`
    Signed distance to a convex polygon (or to each of several) and its gradient (batched points).
:func:`estimate_velocity`, :class:`VelocityTracker`
    Least-squares velocity of bodies from their recent positions.

The barrier
-----------
A kinematic unicycle of radius ``r`` at ``p`` with heading ``e = (cos theta, sin theta)`` moves as
``dp/dt = v e``. For each body ``k`` near it, ``h_k(p)`` is the clearance beyond the allowed one (the
obstacle's signed distance minus ``r`` minus ``obstacle_margin_m``; the centre distance minus ``d_min``
minus ``pair_margin_m``; the wall distance minus ``r`` minus the margin). The filter keeps

    dh_k/dt = grad h_k . (v e - q_k) >= -rho_k alpha h_k

(``q_k`` the other body's velocity), the continuous-time control-barrier condition that keeps
``h_k >= 0`` forever once it holds (Ames et al., 2019; the Robotarium's barrier certificates use the
same idea for a look-ahead point). Because the position moves only along the heading, each condition
is linear in ``v`` alone (``a_k v >= b_k``) and ``omega`` is free: turning on the spot never brings a
disc closer to anything. ``v = 0`` satisfies every condition with ``h_k >= 0`` and a body that keeps
its share, so stopping is always safe, and the filter is a clip of ``v`` to an interval.

Shares: a pair of robots that both run the filter splits the allowed approach rate (``rho = own_share``
each). A neighbour's measured approach beyond its own share (a robot that stopped obeying, a person,
a moving obstacle) is added to this robot's bound in full, so the others keep clear of a robot whose
driver froze. A non-cooperative body gets ``rho = 1`` and its whole velocity.

When no speed satisfies every condition (already inside a margin and facing into it, or pushed by a
body the robot cannot outrun) the filter picks the speed with the smallest largest violation, which is
``0`` whenever only the robot's own motion could make things worse.

Discrete time: the filter runs at the control rate with the command held in between; with
``alpha * period`` well below 1 the barrier's decrease per period is bounded, and the curvature of the
distance (at least the body radius) adds at most ``(v period)^2 / (2 r)`` (under 0.2 mm at 20 Hz and
0.3 m/s), which the margins cover.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]


class Bound(IntEnum):
    """What limited a robot's speed in :func:`filter_commands`."""

    NONE = 0  # the desired command was safe
    OBSTACLE = 1
    WALL = 2
    ROBOT = 3  # a cooperative robot
    BODY = 4  # a non-cooperative body (a person, a robot that stopped obeying)


@dataclass(frozen=True)
class BarrierSettings:
    """Settings of the safety filter.

    Attributes
    ----------
    enabled : bool
        Off: commands pass unchanged (for comparisons only; a robot should never run without it).
    obstacle_rate : float
        ``alpha`` of the obstacle and wall barriers, 1/s: the clearance may shrink at most at
        ``alpha h`` m/s. With ``v_max`` 0.3 m/s the filter acts only within ``v_max / alpha`` of the
        margin (38 mm at 8/s); ``alpha`` times the control period stays well below 1 (0.4 at 20 Hz).
    pair_rate : float
        ``alpha`` of robot-robot and body barriers, 1/s.
    obstacle_margin : float
        Clearance kept beyond the body radius from obstacles and walls, m (covers the discrete-time
        error and the pose noise that the planners' own margins do not).
    pair_margin : float
        Clearance kept beyond ``d_min`` between robots (and beyond the sum of radii from a body), m.
    own_share : float
        Fraction of a robot pair's allowed approach rate each robot takes (0.5: reciprocal).
    """

    enabled: bool = True
    obstacle_rate: float = field(default=8.0, metadata={"gt": 0.0, "le": 100.0})
    pair_rate: float = field(default=8.0, metadata={"gt": 0.0, "le": 100.0})
    obstacle_margin: float = field(default=0.002, metadata={"ge": 0.0, "le": 0.2})
    pair_margin: float = field(default=0.002, metadata={"ge": 0.0, "le": 0.2})
    own_share: float = field(default=0.5, metadata={"gt": 0.0, "le": 1.0})


@dataclass(frozen=True, eq=False)
class BarrierWorld:
    """The geometry the filter keeps clear of.

    Attributes
    ----------
    obstacles : tuple of ndarray, each shape (K, 2)
        Convex obstacle polygons, vertices in counter-clockwise order, m.
    arena : tuple (x_min, x_max, y_min, y_max) or None
        The floor's walls, m (None: no walls).
    d_min : float
        Smallest allowed centre distance between two robots, m.
    obstacle_velocities : ndarray, shape (P, 2), optional
        Constant velocity of each obstacle, m/s (default: all static).
    """

    obstacles: tuple[FloatArray, ...]
    arena: tuple[float, float, float, float] | None
    d_min: float
    obstacle_velocities: FloatArray | None = None

    def polygon_set(self) -> PolygonSet:
        """The obstacles as a :class:`PolygonSet` (built once)."""
        cached = self.__dict__.get("_polygon_set")
        if cached is None:
            cached = PolygonSet(self.obstacles)
            object.__setattr__(self, "_polygon_set", cached)
        return cached

    def velocities(self) -> FloatArray:
        if self.obstacle_velocities is None:
            return np.zeros((len(self.obstacles), 2))
        return np.asarray(self.obstacle_velocities, dtype=float).reshape(len(self.obstacles), 2)


@dataclass(frozen=True, eq=False)
class Discs:
    """Other bodies, as discs.

    Attributes
    ----------
    positions : ndarray, shape (M, 2)
        Centres, m.
    velocities : ndarray, shape (M, 2)
        Measured velocities, m/s.
    clearance : ndarray, shape (M,)
        Centre distance to keep from each, m (``d_min`` for a robot; robot radius plus the body's
        radius for a foreign body).
    cooperative : ndarray of bool, shape (M,)
        True for a robot that runs this filter too (it keeps its share of the approach).
    """

    positions: FloatArray
    velocities: FloatArray
    clearance: FloatArray
    cooperative: BoolArray

    @staticmethod
    def empty() -> Discs:
        return Discs(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=bool))

    @staticmethod
    def robots(
        positions: ArrayLike,
        velocities: ArrayLike,
        d_min: float,
        cooperative: ArrayLike | None = None,
    ) -> Discs:
        """Robots at ``positions`` (M, 2) with ``velocities`` (M, 2), all kept ``d_min`` apart."""
        P = np.asarray(positions, dtype=float).reshape(-1, 2)
        V = np.asarray(velocities, dtype=float).reshape(-1, 2)
        coop = np.ones(len(P), dtype=bool) if cooperative is None else np.asarray(cooperative, dtype=bool)
        return Discs(P, V, np.full(len(P), float(d_min)), coop)

    def __len__(self) -> int:
        return len(self.positions)


@dataclass(frozen=True, eq=False)
class FilterResult:
    """Output of :func:`filter_commands` for R robots.

    Attributes
    ----------
    v, omega : ndarray, shape (R,)
        The safe commands, m/s and rad/s (``omega`` is the desired one).
    bound : ndarray of int, shape (R,)
        A :class:`Bound` value: what limited the speed (``NONE``: unchanged).
    h_min : ndarray, shape (R,)
        Smallest barrier value of each robot, m (negative: already inside a margin).
    infeasible : ndarray of bool, shape (R,)
        No speed satisfied every condition (the least-violating one was taken).
    """

    v: FloatArray
    omega: FloatArray
    bound: IntArray
    h_min: FloatArray
    infeasible: BoolArray

    @property
    def modified(self) -> BoolArray:
        return np.asarray(self.bound != Bound.NONE)


def polygon_distance(points: ArrayLike, vertices: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Signed distance from points (n, 2) to the convex polygon ``vertices`` (K, 2, CCW), and its gradient.

    Returns
    -------
    sd : ndarray, shape (n,)
        Euclidean signed distance, m (positive outside, negative inside).
    grad : ndarray, shape (n, 2)
        Unit gradient of ``sd``: from the nearest boundary point towards the point outside; the outward
        normal of the least-violated face inside.
    """
    P = np.asarray(points, dtype=float).reshape(-1, 2)
    V = np.asarray(vertices, dtype=float).reshape(-1, 2)
    E = np.roll(V, -1, axis=0) - V  # (K, 2) edges, CCW
    L = np.linalg.norm(E, axis=1)
    normals = np.stack([E[:, 1], -E[:, 0]], axis=1) / L[:, None]  # outward for CCW
    offsets = np.einsum("kd,kd->k", normals, V)
    AP = P[:, None, :] - V[None, :, :]  # (n, K, 2)
    t = np.clip(np.einsum("nkd,kd->nk", AP, E) / (L * L), 0.0, 1.0)
    diff = AP - t[:, :, None] * E[None]
    d2 = np.einsum("nkd,nkd->nk", diff, diff)
    f = np.argmin(d2, axis=1)
    idx = np.arange(len(P))
    dist = np.sqrt(d2[idx, f])
    depth = P @ normals.T - offsets  # (n, K): all <= 0 inside
    fmax = np.argmax(depth, axis=1)
    inside = depth[idx, fmax] <= 0.0
    sd = np.where(inside, depth[idx, fmax], dist)
    with np.errstate(invalid="ignore", divide="ignore"):
        g_out = diff[idx, f] / dist[:, None]
    grad = np.where((inside | (dist < 1e-12))[:, None], normals[fmax], g_out)
    return np.asarray(sd), np.asarray(grad)


class PolygonSet:
    """Several convex polygons (CCW vertices) for batched signed distances to all of them at once.

    Polygons with fewer vertices than the largest are padded by repeating their last vertex: the
    padding edges have zero length (their distance is the vertex's) and no face.
    """

    def __init__(self, polygons: Sequence[ArrayLike]) -> None:
        polys = [ccw(p) for p in polygons]
        self.n = len(polys)
        K = max((len(p) for p in polys), default=1)
        V = np.zeros((self.n, K, 2))
        face = np.zeros((self.n, K), dtype=bool)
        for i, p in enumerate(polys):
            V[i, : len(p)] = p
            V[i, len(p) :] = p[-1]
            face[i, : len(p)] = True
        nxt = np.roll(V, -1, axis=1)
        for i, p in enumerate(polys):  # the last real edge closes the polygon
            nxt[i, len(p) - 1] = p[0]
        self.V = V
        self.E = nxt - V
        L = np.linalg.norm(self.E, axis=2)
        self.L2 = np.maximum(L * L, 1e-18)
        Ls = np.where(L > 1e-12, L, 1.0)
        self.normals = np.stack([self.E[..., 1], -self.E[..., 0]], axis=2) / Ls[..., None]
        self.offsets = np.einsum("pkd,pkd->pk", self.normals, V)
        self.face = face
        # broadcast-ready components for :meth:`distance`
        self._vx, self._vy = V[None, :, :, 0], V[None, :, :, 1]
        self._ex, self._ey = self.E[None, :, :, 0], self.E[None, :, :, 1]
        self._inv_l2 = 1.0 / self.L2[None]
        self._nx, self._ny = self.normals[None, :, :, 0], self.normals[None, :, :, 1]
        self._pad = np.where(face, 0.0, -np.inf)[None]

    def distance(
        self, points: ArrayLike, cols: ArrayLike | None = None, shift: ArrayLike | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """Signed distances (n, P) and unit gradients (n, P, 2) of points (n, 2) to every polygon (or
        to the polygons ``cols`` only: (n, len(cols))), each polygon moved by ``shift`` (P or len(cols),
        2) when given."""
        Pt = np.asarray(points, dtype=float).reshape(-1, 2)
        n = len(Pt)
        c = slice(None) if cols is None else np.asarray(cols, dtype=np.int64)
        vx, vy, ex, ey = self._vx[:, c], self._vy[:, c], self._ex[:, c], self._ey[:, c]
        if shift is not None:
            sh = np.asarray(shift, dtype=float).reshape(-1, 2)
            vx = vx + sh[None, :, 0, None]
            vy = vy + sh[None, :, 1, None]
        nx, ny = self._nx[:, c], self._ny[:, c]
        m = vx.shape[1]
        if m == 0:
            return np.zeros((n, 0)), np.zeros((n, 0, 2))
        ax = Pt[:, 0, None, None] - vx  # (n, P, K)
        ay = Pt[:, 1, None, None] - vy
        t = np.clip((ax * ex + ay * ey) * self._inv_l2[:, c], 0.0, 1.0)
        dx = ax - t * ex
        dy = ay - t * ey
        d2 = dx * dx + dy * dy
        f = np.argmin(d2, axis=2)[..., None]
        dist = np.sqrt(np.take_along_axis(d2, f, axis=2)[..., 0])
        depth = ax * nx + ay * ny + self._pad[:, c]  # n . (p - v_k): <= 0 inside every face
        fmax = np.argmax(depth, axis=2)[..., None]
        dmax = np.take_along_axis(depth, fmax, axis=2)[..., 0]
        inside = dmax <= 0.0
        sd = np.where(inside, dmax, dist)
        flat = inside | (dist < 1e-12)
        safe = np.where(flat, 1.0, dist)
        nxf = np.take_along_axis(np.broadcast_to(nx, ax.shape), fmax, axis=2)[..., 0]
        nyf = np.take_along_axis(np.broadcast_to(ny, ax.shape), fmax, axis=2)[..., 0]
        gx = np.where(flat, nxf, np.take_along_axis(dx, f, axis=2)[..., 0] / safe)
        gy = np.where(flat, nyf, np.take_along_axis(dy, f, axis=2)[..., 0] / safe)
        return np.asarray(sd), np.stack([gx, gy], axis=2)


def ccw(vertices: ArrayLike) -> FloatArray:
    """``vertices`` (K, 2) in counter-clockwise order (reversed when given clockwise)."""
    V = np.asarray(vertices, dtype=float).reshape(-1, 2)
    x, y = V[:, 0], V[:, 1]
    area = float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    return V if area > 0 else np.asarray(V[::-1].copy())


def estimate_velocity(times: ArrayLike, positions: ArrayLike, min_span: float = 0.05) -> FloatArray:
    """Least-squares velocity (2,) of positions (n, 2) sampled at ``times`` (n,), m/s.

    Zero when fewer than two samples span ``min_span`` seconds (no honest estimate yet).
    """
    t = np.asarray(times, dtype=float).reshape(-1)
    P = np.asarray(positions, dtype=float).reshape(-1, 2)
    if len(t) < 2 or float(t.max() - t.min()) < min_span:
        return np.zeros(2)
    tc = t - t.mean()
    den = float(tc @ tc)
    return np.asarray(tc @ (P - P.mean(axis=0)) / den)


class VelocityTracker:
    """Recent positions of M bodies and their least-squares velocities over ``window`` seconds.

    Parameters
    ----------
    window : float
        Span of the positions used, s (longer: less noise, more lag).
    """

    def __init__(self, window: float = 0.3) -> None:
        self.window = float(window)
        self._t: list[float] = []
        self._p: list[FloatArray] = []

    def add(self, t: float, positions: ArrayLike) -> None:
        """Positions (M, 2) of every body measured at ``t`` (s); older samples past the window go."""
        self._t.append(float(t))
        self._p.append(np.asarray(positions, dtype=float).reshape(-1, 2).copy())
        while len(self._t) > 2 and self._t[-1] - self._t[0] > self.window:
            self._t.pop(0)
            self._p.pop(0)

    def velocities(self) -> FloatArray:
        """Velocities (M, 2), m/s (zero until the samples span a twentieth of a second)."""
        if not self._p:
            return np.zeros((0, 2))
        P = np.stack(self._p, axis=0)  # (n, M, 2)
        t = np.asarray(self._t)
        if len(t) < 2 or float(t[-1] - t[0]) < 0.05:
            return np.zeros(P.shape[1:])
        tc = t - t.mean()
        return np.asarray(np.einsum("n,nmd->md", tc, P - P.mean(axis=0)) / float(tc @ tc))


def _rows(
    poses: FloatArray,
    radii: FloatArray,
    world: BarrierWorld,
    others: Discs,
    self_index: IntArray,
    s: BarrierSettings,
) -> tuple[FloatArray, FloatArray, FloatArray, IntArray]:
    """The conditions ``a v >= b`` of every robot: ``a, b, h`` (R, K) and the kind of each row (K,)."""
    R = len(poses)
    p = poses[:, :2]
    e = np.stack([np.cos(poses[:, 2]), np.sin(poses[:, 2])], axis=1)
    A: list[FloatArray] = []
    B: list[FloatArray] = []
    H: list[FloatArray] = []
    kinds: list[int] = []
    vel = world.velocities()
    if world.obstacles:
        sd_all, g_all = world.polygon_set().distance(p)  # (R, P), (R, P, 2)
        for o in range(len(world.obstacles)):
            g = g_all[:, o]
            h = sd_all[:, o] - radii - s.obstacle_margin
            drift = np.maximum(0.0, g @ vel[o])
            A.append(np.einsum("rd,rd->r", g, e))
            B.append(-s.obstacle_rate * h + drift)
            H.append(h)
            kinds.append(int(Bound.OBSTACLE))
    if world.arena is not None:
        x0, x1, y0, y1 = world.arena
        for dist, g in (
            (p[:, 0] - x0, np.array([1.0, 0.0])),
            (x1 - p[:, 0], np.array([-1.0, 0.0])),
            (p[:, 1] - y0, np.array([0.0, 1.0])),
            (y1 - p[:, 1], np.array([0.0, -1.0])),
        ):
            h = dist - radii - s.obstacle_margin
            A.append(e @ g)
            B.append(-s.obstacle_rate * h)
            H.append(h)
            kinds.append(int(Bound.WALL))
    M = len(others)
    if M:
        d = p[:, None, :] - others.positions[None, :, :]  # (R, M, 2), from the other to the robot
        dist = np.linalg.norm(d, axis=2)
        n = d / np.maximum(dist, 1e-9)[:, :, None]
        h = dist - others.clearance[None, :] - s.pair_margin
        rho = np.where(others.cooperative, s.own_share, 1.0)[None, :]
        approach = np.einsum("rmd,md->rm", n, others.velocities)  # the other's speed towards the robot
        excess = np.maximum(0.0, approach - (1.0 - rho) * s.pair_rate * np.maximum(h, 0.0))
        a = np.einsum("rmd,rd->rm", n, e)
        b = -rho * s.pair_rate * h + excess
        own = np.zeros((R, M), dtype=bool)
        valid = (self_index >= 0) & (self_index < M)
        own[np.flatnonzero(valid), self_index[valid]] = True
        a = np.where(own, 0.0, a)
        b = np.where(own, -np.inf, b)
        h = np.where(own, np.inf, h)
        for m in range(M):
            A.append(a[:, m])
            B.append(b[:, m])
            H.append(h[:, m])
            kinds.append(int(Bound.ROBOT if others.cooperative[m] else Bound.BODY))
    if not A:
        z = np.zeros((R, 0))
        return z, z, z, np.zeros(0, dtype=np.int64)
    return np.stack(A, axis=1), np.stack(B, axis=1), np.stack(H, axis=1), np.asarray(kinds, dtype=np.int64)


def safe_speed_interval(
    a: FloatArray, b: FloatArray, v_min: float, v_max: float
) -> tuple[FloatArray, FloatArray]:
    """Per robot, the interval ``[lo, hi]`` of speeds with ``a v >= b`` for every row (R, K) within
    ``[v_min, v_max]``; ``lo > hi`` where no speed satisfies them all. Rows with ``a ~ 0`` do not
    depend on the speed and are left out."""
    eps = 1e-9
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = b / np.where(np.abs(a) > eps, a, 1.0)
    lo = np.max(np.where(a > eps, ratio, -np.inf), axis=1, initial=-np.inf)
    hi = np.min(np.where(a < -eps, ratio, np.inf), axis=1, initial=np.inf)
    return np.maximum(lo, v_min), np.minimum(hi, v_max)


def _least_violating(a: FloatArray, b: FloatArray, v_min: float, v_max: float, v_des: float) -> float:
    """The speed in ``[v_min, v_max]`` with the smallest largest violation ``max_k (b_k - a_k v)``
    (rows of one robot), nearest ``v_des`` among ties: the minimum of a convex piecewise-linear
    function, at an end or where two rows cross."""
    cand = [v_min, v_max, min(max(v_des, v_min), v_max), min(max(0.0, v_min), v_max)]
    K = len(a)
    for i in range(K):
        for j in range(i + 1, K):
            da = a[i] - a[j]
            if abs(da) > 1e-12:
                v = (b[i] - b[j]) / da
                if v_min <= v <= v_max:
                    cand.append(float(v))
    c = np.asarray(cand)
    worst = np.max(b[None, :] - a[None, :] * c[:, None], axis=1)
    best = worst.min()
    near = np.flatnonzero(worst <= best + 1e-12)
    return float(c[near[np.argmin(np.abs(c[near] - v_des))]])


def filter_commands(
    poses: ArrayLike,
    v_des: ArrayLike,
    omega_des: ArrayLike,
    radii: ArrayLike,
    world: BarrierWorld,
    others: Discs,
    v_min: float,
    v_max: float,
    settings: BarrierSettings,
    self_index: Sequence[int] | IntArray | None = None,
) -> FilterResult:
    """The safe commands closest to the desired ones, for R robots at once.

    Parameters
    ----------
    poses : array_like, shape (R, 3)
        Each robot's pose (x, y, theta), m and rad (the driver's estimate of now).
    v_des, omega_des : array_like, shape (R,)
        Desired commands, m/s and rad/s (already within the limits).
    radii : array_like, shape (R,)
        Body radii, m.
    world : BarrierWorld
    others : Discs
        Every other body (M); a robot of the batch may appear in it too (``self_index``).
    v_min, v_max : float
        Speed limits, m/s.
    settings : BarrierSettings
    self_index : sequence of int, shape (R,), optional
        Index of robot r in ``others`` (-1: not there), so that a robot ignores itself.

    Returns
    -------
    FilterResult
    """
    X = np.asarray(poses, dtype=float).reshape(-1, 3)
    R = len(X)
    vd = np.asarray(v_des, dtype=float).reshape(R)
    wd = np.asarray(omega_des, dtype=float).reshape(R)
    if not settings.enabled:
        return FilterResult(
            vd.copy(), wd.copy(), np.zeros(R, dtype=np.int64), np.full(R, np.inf), np.zeros(R, bool)
        )
    rad = np.asarray(radii, dtype=float).reshape(R)
    si = np.full(R, -1, dtype=np.int64) if self_index is None else np.asarray(self_index, dtype=np.int64)
    a, b, h, kinds = _rows(X, rad, world, others, si, settings)
    lo, hi = safe_speed_interval(a, b, v_min, v_max)
    feasible = lo <= hi
    v = np.where(feasible, np.clip(vd, lo, np.maximum(lo, hi)), 0.0)
    for r in np.flatnonzero(~feasible):
        v[r] = _least_violating(a[r], b[r], v_min, v_max, float(vd[r]))
    bound = np.zeros(R, dtype=np.int64)
    if a.shape[1]:
        slack = a * v[:, None] - b  # >= 0 where a row holds
        changed = np.abs(v - vd) > 1e-12
        tight = np.argmin(np.where(np.isfinite(slack), slack, np.inf), axis=1)
        bound = np.where(changed, kinds[tight], int(Bound.NONE)).astype(np.int64)
    h_min = h.min(axis=1, initial=np.inf) if h.shape[1] else np.full(R, np.inf)
    return FilterResult(v, wd.copy(), bound, np.asarray(h_min), np.asarray(~feasible))
