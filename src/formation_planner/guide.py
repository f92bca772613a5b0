"""Global guidance: shortest obstacle-free paths on the visibility graph of the inflated obstacles.

The receding-horizon planners see only a few seconds ahead. Two cost terms therefore use the geodesic
(obstacle-aware) distance to the goal instead of the straight line:

* the seed's reference trajectory (C3, eq. 20) follows the shortest obstacle-free path from the robot
  to its goal. *Interpretation:* the seed took "the shortest trajectory between the initial and goal
  points without considering obstacles"; with no obstacle in the way the two coincide, and with one in
  the way the straight line would pull the robot into it;
* the goal term (C1, eq. 18) of each step pulls towards the first point of that path seen from the
  nominal position (the goal itself when it is in sight), which is the local gradient of the
  geodesic distance, so that a short horizon never parks a robot against an obstacle face.

Entry points
------------
:class:`Router`
    Visibility graph of a set of convex obstacles inflated by a clearance; :meth:`Router.path`,
    :meth:`Router.waypoints` (batched next waypoint and remaining length), :meth:`Router.blocked`.
:func:`sample_path`
    Points along a polyline at given arc lengths.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import shortest_path

from .geometry import ConvexPolygon
from .scenario import Arena

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_PEN_TOL = 1e-7  # m: a segment must enter a polygon's interior by more than this to be blocked


def segments_cross_polygon(a: FloatArray, b: FloatArray, poly: ConvexPolygon) -> BoolArray:
    """For segments ``a[i]``–``b[i]`` (n, 2), whether each passes through the open interior of ``poly``.

    Vectorised Cyrus–Beck clipping: a segment that only touches the boundary (runs along an edge or
    through a vertex) does not cross.
    """
    d = b - a
    num = poly.offsets[None, :] - a @ poly.normals.T  # (n, F): inside face f iff num > den * t
    den = d @ poly.normals.T
    par = np.abs(den) < 1e-12
    outside_par = np.any(par & (num <= 1e-9), axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(par, np.nan, num / np.where(par, 1.0, den))
    upper = np.where(den > 0, ratio, np.inf)
    lower = np.where(den < 0, ratio, -np.inf)
    t1 = np.minimum(1.0, np.nanmin(np.where(par, np.inf, upper), axis=1))
    t0 = np.maximum(0.0, np.nanmax(np.where(par, -np.inf, lower), axis=1))
    length = np.linalg.norm(d, axis=1)
    return np.asarray(~outside_par & ((t1 - t0) * length > _PEN_TOL))


def sample_path(path: FloatArray, s: FloatArray) -> FloatArray:
    """Points (len(s), 2) at arc lengths ``s`` along the polyline ``path`` (M, 2), clamped to its ends."""
    if len(path) == 1:
        return np.repeat(path[:1], len(s), axis=0)
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.clip(s, 0.0, cum[-1])
    x = np.interp(s, cum, path[:, 0])
    y = np.interp(s, cum, path[:, 1])
    return np.stack([x, y], axis=1)


class Router:
    """Shortest paths for a disc of radius ``clearance`` among convex obstacles in an arena.

    Every query is batched: many segments, points or robots per call, all obstacles at once.

    Parameters
    ----------
    obstacles : sequence of ConvexPolygon
        Raw obstacles; the router inflates each by ``clearance``.
    arena : Arena
        The floor; graph vertices closer than ``clearance`` to its edges are dropped.
    clearance : float
        Robot radius plus planning margin, m.
    bevel_angle : float, optional
        Bevel the inflated corners (see :meth:`ConvexPolygon.bevel_normals`), rad.
    """

    def __init__(
        self,
        obstacles: Sequence[ConvexPolygon],
        arena: Arena,
        clearance: float,
        bevel_angle: float | None = None,
    ) -> None:
        self.clearance = float(clearance)
        self.arena = arena
        self.polys = [
            o.inflated(self.clearance)
            if bevel_angle is None
            else o.inflated_bevelled(self.clearance, bevel_angle)
            for o in obstacles
        ]
        P = len(self.polys)
        F = max((p.n_faces for p in self.polys), default=1)
        # Padded face arrays (P, F): a padding face has a zero normal and an infinite offset, so it
        # never separates and never excludes.
        self._n = np.zeros((P, F, 2))
        self._c = np.full((P, F), np.inf)
        for k, p in enumerate(self.polys):
            self._n[k, : p.n_faces] = p.normals
            self._c[k, : p.n_faces] = p.offsets
        verts = [p.vertices for p in self.polys]
        V = np.concatenate(verts) if verts else np.zeros((0, 2))
        owner = (
            np.concatenate([np.full(len(v), k) for k, v in enumerate(verts)]) if verts else np.zeros(0, int)
        )
        keep = np.array([arena.contains(v, self.clearance) for v in V], dtype=bool)
        if len(V):
            inside = self._inside(V)  # (n, P)
            inside[np.arange(len(V)), owner] = False
            keep &= ~inside.any(axis=1)
        self.vertices = V[keep]
        nV = len(self.vertices)
        if nV:
            ii, jj = np.triu_indices(nV, 1)
            blocked = self.blocked(self.vertices[ii], self.vertices[jj])
            W = np.full((nV, nV), np.inf)
            lens = np.linalg.norm(self.vertices[ii] - self.vertices[jj], axis=1)
            W[ii[~blocked], jj[~blocked]] = lens[~blocked]
            W[jj[~blocked], ii[~blocked]] = lens[~blocked]
            np.fill_diagonal(W, 0.0)
            # All-pairs shortest paths on the (undirected) visibility graph. The next vertex from i
            # towards j is the predecessor of i on the shortest path from j.
            # (a stored zero is no edge to csgraph: coincident vertices keep a tiny positive one)
            off = np.isfinite(W) & ~np.eye(nV, dtype=bool)
            graph = csr_matrix(np.where(off, np.maximum(W, 1e-12), 0.0))
            D, pred = shortest_path(graph, method="D", directed=False, return_predecessors=True)
            nxt = pred.T.copy()
            np.fill_diagonal(nxt, np.arange(nV))
            self._D = np.asarray(D, dtype=float)
            self._next = np.asarray(nxt, dtype=np.int64)
        else:
            self._D = np.zeros((0, 0))
            self._next = np.zeros((0, 0), dtype=int)
        self._goal_cache: dict[tuple[float, float], tuple[FloatArray, NDArray[np.int64]]] = {}

    def _depth(self, P: FloatArray) -> FloatArray:
        """``c_f - n_f . p`` for points (n, 2): (n, P, F), all > 0 inside polygon P."""
        return np.asarray(self._c[None] - np.einsum("pfd,nd->npf", self._n, P))

    def _inside(self, P: FloatArray, tol: float = 1e-9) -> BoolArray:
        """(n, P): point n strictly inside inflated obstacle P."""
        if len(self.polys) == 0:
            return np.zeros((len(P), 0), dtype=bool)
        return np.asarray(np.all(self._depth(P) > tol, axis=2))

    def blocked(self, a: ArrayLike, b: ArrayLike, ignore_containing: bool = True) -> BoolArray:
        """Whether each segment ``a[i]``–``b[i]`` crosses an inflated obstacle's interior.

        With ``ignore_containing``, an obstacle that contains an end point of a segment (a robot pushed
        into the margin by noise, a goal on the margin) does not block that segment.
        """
        A = np.atleast_2d(np.asarray(a, dtype=float))
        B = np.atleast_2d(np.asarray(b, dtype=float))
        A, B = np.broadcast_arrays(A, B)
        if len(self.polys) == 0 or len(A) == 0:
            return np.zeros(len(A), dtype=bool)
        num = self._depth(A)  # (S, P, F): inside face f at t iff num > den * t
        den = np.einsum("pfd,sd->spf", self._n, B - A)
        par = np.abs(den) < 1e-12
        outside_par = np.any(par & (num <= 1e-9), axis=2)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = num / np.where(par, 1.0, den)
        t1 = np.minimum(1.0, np.where(~par & (den > 0), ratio, np.inf).min(axis=2))
        t0 = np.maximum(0.0, np.where(~par & (den < 0), ratio, -np.inf).max(axis=2))
        length = np.linalg.norm(B - A, axis=1)[:, None]
        hit = ~outside_par & ((t1 - t0) * length > _PEN_TOL)
        if ignore_containing:
            hit &= ~(self._inside(A) | self._inside(B))
        return np.asarray(hit.any(axis=1))

    def escape(self, points: ArrayLike) -> FloatArray:
        """Points (n, 2) pushed out of every inflated obstacle that contains them, to just outside
        its nearest face (a robot in an obstacle's margin first leaves it, then follows its path)."""
        P = np.array(np.atleast_2d(np.asarray(points, dtype=float)), copy=True)
        if len(self.polys) == 0:
            return P
        for _ in range(3):
            depth = self._depth(P)  # (n, P, F)
            inside = np.all(depth > 0, axis=2)  # (n, P)
            if not inside.any():
                break
            n_i, p_i = np.nonzero(inside)
            first = np.unique(n_i, return_index=True)[1]  # one polygon per point per round
            n_i, p_i = n_i[first], p_i[first]
            f = np.argmin(depth[n_i, p_i], axis=1)
            P[n_i] += (depth[n_i, p_i, f] + 1e-6)[:, None] * self._n[p_i, f]
        return P

    def _goal_table(self, goal: FloatArray) -> tuple[FloatArray, NDArray[np.int64]]:
        """Geodesic distance from each vertex to ``goal`` and the best vertex-to-goal exit."""
        key = (round(float(goal[0]), 9), round(float(goal[1]), 9))
        hit = self._goal_cache.get(key)
        if hit is not None:
            return hit
        nV = len(self.vertices)
        if nV == 0:
            res = (np.zeros(0), np.zeros(0, dtype=np.int64))
        else:
            vis = ~self.blocked(self.vertices, np.repeat(goal[None], nV, axis=0))
            direct = np.where(vis, np.linalg.norm(self.vertices - goal, axis=1), np.inf)
            total = self._D + direct[None, :]  # via vertex j, then straight to the goal
            exit_ = np.argmin(total, axis=1).astype(np.int64)
            res = (total[np.arange(nV), exit_], exit_)
        if len(self._goal_cache) > 256:
            self._goal_cache.clear()
        self._goal_cache[key] = res
        return res

    def _first_vertex(self, P: FloatArray, G: FloatArray) -> tuple[NDArray[np.int64], FloatArray]:
        """For points P (n, 2) with goals G (n, 2): the best first vertex and the geodesic length via it
        (inf where no vertex leads to the goal)."""
        n, nV = len(P), len(self.vertices)
        Dg = np.stack([self._goal_table(g)[0] for g in G]) if n else np.zeros((0, nV))
        # The cost via vertex v is |p - v| + Dg[v] where v is in sight. Vertices are tried in order of
        # that cost, a few at a time, and a point is done at its first visible one: the same answer
        # as testing every vertex (the visibility test was most of a replan's guidance time), with a
        # few segments per point instead of nV.
        cost = np.linalg.norm(P[:, None, :] - self.vertices[None], axis=2) + Dg  # (n, nV)
        order = np.argsort(cost, axis=1, kind="stable")
        best = np.zeros(n, dtype=np.int64)
        best_cost = np.full(n, np.inf)
        todo = np.flatnonzero(np.isfinite(cost[np.arange(n), order[:, 0]])) if n and nV else np.zeros(0, int)
        step = 4
        for c0 in range(0, nV, step):
            if len(todo) == 0:
                break
            cand = order[todo, c0 : c0 + step]  # (m, c)
            m, c = cand.shape
            vis = ~self.blocked(np.repeat(P[todo], c, axis=0), self.vertices[cand.reshape(-1)]).reshape(m, c)
            vis &= np.isfinite(cost[todo[:, None], cand])
            found = vis.any(axis=1)
            first = np.argmax(vis, axis=1)
            rows = todo[found]
            best[rows] = cand[found, first[found]]
            best_cost[rows] = cost[rows, best[rows]]
            todo = todo[~found]
        return best, best_cost

    def waypoints(self, points: ArrayLike, goal: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """First waypoint towards the goal and the geodesic distance to it, for each point.

        Parameters
        ----------
        points : array_like, shape (n, 2)
        goal : array_like, shape (2,) or (n, 2)
            One goal for all points, or one per point.

        Returns
        -------
        targets : ndarray, shape (n, 2)
            The goal where it is in sight, else the first vertex of the shortest path. Where the goal
            cannot be reached at all, the goal itself.
        remaining : ndarray, shape (n,)
            Geodesic distance to the goal, m (straight-line distance where unreachable). A point
            inside an obstacle's margin is judged from its escape point (so that obstacle still blocks)
            and keeps the target seen from there: it need not climb back out first.
        """
        P0 = np.atleast_2d(np.asarray(points, dtype=float))
        P = self.escape(P0)
        n = len(P)
        G = np.broadcast_to(np.asarray(goal, dtype=float), (n, 2))
        direct = np.linalg.norm(P - G, axis=1)
        goal_vis = ~self.blocked(P, G)
        targets = np.array(G, copy=True)
        remaining = direct.copy()
        need = np.flatnonzero(~goal_vis)
        if len(self.vertices) and len(need):
            best, cost = self._first_vertex(P[need], G[need])
            ok = np.isfinite(cost)
            targets[need[ok]] = self.vertices[best[ok]]
            remaining[need[ok]] = cost[ok]
        remaining += np.linalg.norm(P - P0, axis=1)
        return targets, remaining

    def geodesic(self, points: ArrayLike, goal: ArrayLike) -> FloatArray:
        """Geodesic distance (n,) from each point (n, 2) to ``goal`` (2,), m; ``inf`` where the goal
        cannot be reached (unlike :meth:`waypoints`, which falls back to the straight line)."""
        P = self.escape(np.atleast_2d(np.asarray(points, dtype=float)))
        n = len(P)
        G = np.broadcast_to(np.asarray(goal, dtype=float), (n, 2))
        out = np.where(self.blocked(P, G), np.inf, np.linalg.norm(P - G, axis=1))
        need = np.flatnonzero(~np.isfinite(out))
        if len(self.vertices) and len(need):
            _, cost = self._first_vertex(P[need], G[need])
            out[need] = cost
        return np.asarray(out)

    def paths(self, starts: ArrayLike, goals: ArrayLike) -> list[FloatArray]:
        """Shortest obstacle-free polylines from each start (n, 2) to its goal (n, 2).

        A start inside an inflated obstacle first leaves it by the shortest way. Falls back to the
        straight segment when no path exists (a goal walled in).
        """
        S0 = np.atleast_2d(np.asarray(starts, dtype=float))
        S = self.escape(S0)
        n = len(S)
        G = np.broadcast_to(np.asarray(goals, dtype=float), (n, 2))
        direct = ~self.blocked(S, G)
        out: list[FloatArray] = []
        need = np.flatnonzero(~direct)
        firsts: dict[int, tuple[int, float]] = {}
        if len(self.vertices) and len(need):
            best, cost = self._first_vertex(S[need], G[need])
            firsts = {int(i): (int(b), float(c)) for i, b, c in zip(need, best, cost, strict=True)}
        for i in range(n):
            head = [S0[i]] if np.linalg.norm(S[i] - S0[i]) > 1e-9 else []
            pts = [S[i]]
            if i in firsts and np.isfinite(firsts[i][1]):
                first = firsts[i][0]
                _, exit_ = self._goal_table(G[i])
                pts.append(self.vertices[first])
                cur, last = first, int(exit_[first])
                guard = 0
                while cur != last and guard <= len(self.vertices):
                    cur = int(self._next[cur, last])
                    pts.append(self.vertices[cur])
                    guard += 1
            pts.append(np.array(G[i]))
            out.append(np.array(head + pts))
        return out

    def path(self, start: ArrayLike, goal: ArrayLike) -> FloatArray:
        """Shortest obstacle-free polyline from ``start`` to ``goal``, shape (M, 2) (see :meth:`paths`)."""
        return self.paths(
            np.asarray(start, dtype=float).reshape(1, 2), np.asarray(goal, dtype=float).reshape(1, 2)
        )[0]


def path_lengths(
    obstacles: Sequence[ConvexPolygon],
    arena: Arena,
    starts: ArrayLike,
    radii: ArrayLike,
    slots: ArrayLike,
    margin: float = 0.02,
) -> FloatArray:
    """Shortest obstacle-free path lengths (n, m) from each start (n, 2) to each slot (m, 2), m, for a
    disc of each start's radius (n,) plus ``margin`` (``inf`` where a slot cannot be reached)."""
    S = np.atleast_2d(np.asarray(starts, dtype=float))
    Q = np.atleast_2d(np.asarray(slots, dtype=float))
    rad = np.broadcast_to(np.asarray(radii, dtype=float), (len(S),))
    out = np.empty((len(S), len(Q)))
    for r in np.unique(rad):
        router = Router(obstacles, arena, float(r) + margin)
        rows = np.flatnonzero(rad == r)
        for j, q in enumerate(Q):
            out[rows, j] = router.geodesic(S[rows], q)
    return out
