"""One receding-horizon MILP of the seed (§3.2), built for HiGHS and solved within a time limit.

Entry points
------------
:class:`MilpProblem`
    Everything one replan needs, as arrays: initial states, the nominal trajectory to linearise
    around, per-step goal targets, the reference, the formation, the inflated obstacles, the
    separation distances and the position boxes.
:func:`solve_milp`
    Build the MILP, warm-start it (binaries fixed to the nominal's choices, solved as an LP, handed to
    the MILP as an incumbent), solve within a time limit, return a :class:`MilpSolution`.

Formulation
-----------
*Dynamics* (seed eq. 14–17). Euler unicycle ``x+ = x + dt v cos(phi)``, ``y+ = y + dt v sin(phi)``,
``phi+ = phi + dt omega``, linearised around the nominal ``(phi_bar, v_bar)`` of each step (the
first-order Taylor expansion, including the affine term that the seed's eq. 16–17 leave out)::

    x+ = x + dt (cos(phi_bar) v - v_bar sin(phi_bar) (phi - phi_bar))
    y+ = y + dt (sin(phi_bar) v + v_bar cos(phi_bar) (phi - phi_bar))

With ``midpoint`` (the planner's default) the heading of each step is taken at mid-step,
``phi + dt omega / 2``: the seed's Euler chord misses the arc that a turning robot drives by about
``v dt sin(omega dt / 2)`` (9 mm per 0.2 s step at 1.5 rad/s), which a robot following an older plan
for a few cycles (a fallback) accumulates; the midpoint chord is the arc's own. *Interpretation:* the
seed's eq. 14 is Euler; Euler remains available (``discretisation: euler``).

Positions enter linearly, so the linearisation error comes from the heading alone:
``|phi_k - phi_bar_k| <= heading_trust`` bounds it. Every position lies in a box: the trust region
around the nominal, the reach set ``|p_k - p_0|_inf <= k v_max dt`` and the arena shrunk by the
robot radius.

*Costs* (seed eq. 18–21). HiGHS (like ``scipy.optimize.milp``) takes a linear objective only, so each
squared 2-norm ``||e||^2`` of the seed becomes a polygonal norm ``max_j u_j . e`` (an epigraph
variable and one row per direction). The directions are turned so that one is aligned with the
nominal value of ``e``: far from its target a term is then exact along the nominal and only the few
directions that can be active inside the box are kept (often 2–3 rows instead of 8). The polygonal
norm lies between ``cos(pi / K) ||e||`` and ``||e||``; unlike a 1-norm in world axes it does not
favour axis-aligned paths, and being linear rather than squared the goal term pulls with constant
strength up to the goal, so robots arrive instead of creeping. Terms:

* C1 goal: ``w_goal sum_k ||p_k - g_k||`` (``norm_faces`` directions) with ``g_k`` the goal or, where
  an obstacle hides it, the first waypoint of the shortest path (see :mod:`formation_planner.guide`);
* C2 smoothness: ``w_smooth dt sum_k (|v_k| + |omega_k|)``, the seed's ``||x_{k+1} - x_k||`` over position
  and heading (1 m per rad, as the seed's unweighted state) written with split inputs, no rows;
* C3 reference: ``w_ref sum_k ||p_k - ref_k||`` (``aux_norm_faces`` directions);
* C4 leader: ``w_leader sum_k ||p_k^i - p_k^leader - r_lf^i||`` for every follower (``aux_norm_faces``).

C3 and C4 may be summed over every ``aux_stride``-th step only, with their weights scaled by the
stride: the same sums on a coarser grid, for fewer rows.

*Obstacles* (seed eq. 24) on each obstacle pushed out by the robot radius plus a margin: for each
*segment* ``p_k -> p_{k+1}``, binaries ``z_f`` with ``sum_f z_f >= 1`` and, for each face ``f``, both end
points on its outer side: ``n_f . p_k >= c_f - M (1 - z_f)`` and the same for ``p_{k+1}``. A half-plane
is convex, so the whole segment is outside the obstacle: no corner cutting between samples.

*Separation* (seed eq. 25). ``||p_i - p_j|| >= d`` is non-convex; it is replaced by "outside a regular
polygon that circumscribes the disc of radius d": ``s_f . (p_i - p_j) >= d`` for some face ``f``. Since
``||r|| >= s_f . r`` for a unit ``s_f``, this implies the true constraint (sound). Both robots share the
time grid, so their relative position moves linearly between samples, and requiring the same face at
both ends of each segment keeps them apart between samples too (no swapping through each other).

*Big-M* per row: ``M = c_f - min over the box of n_f . p``, the least value that makes the row inactive
anywhere the variable may be; never a fixed 5000.

*Pruning* (``prune``), per disjunction (one segment, one obstacle or pair):

1. dropped when some face holds everywhere in the boxes of both end points;
2. a face is dropped when no point of a box satisfies it;
3. when the nominal clears its best face by at least ``decision_band`` at both end points, that face
   alone is kept as a plain linear row; otherwise faces whose nominal slack is below
   ``-decision_band`` are dropped (a restriction: sound, it only removes options far from the
   nominal, which later replans reconsider as the nominal moves);
4. a disjunction left with one face becomes plain linear rows; binaries remain only for real choices
   near the nominal (a corner being rounded, two robots deciding who passes first).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from enum import Enum

import highspy
import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from .exceptions import ProblemDefinitionError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

_INF = highspy.kHighsInf
_MARGIN_COST = 50.0  # per metre of safety margin given up, per segment (dwarfs the seed's costs per metre)
_ELASTIC_COST = 1e4  # per metre of slack while repairing a warm start


class SolveStatus(str, Enum):
    """Outcome of :func:`solve_milp`."""

    OPTIMAL = "optimal"
    FEASIBLE = "feasible_within_limit"
    INFEASIBLE = "infeasible"
    NO_SOLUTION = "no_solution_within_limit"


@dataclass(frozen=True, eq=False)
class MilpProblem:
    """Arrays of one replan (R robots, horizon N, O obstacles).

    Attributes
    ----------
    dt : float
        Step, s.
    x0 : ndarray, shape (R, 3)
        Current ``(x, y, theta)``; theta on the nominal's branch (unwrapped).
    nominal_states : ndarray, shape (R, N+1, 3)
        Linearisation point; centre of the trust region.
    nominal_inputs : ndarray, shape (R, N, 2)
        Nominal ``(v, omega)``.
    goal_targets : ndarray, shape (R, N, 2)
        Target of C1 at steps 1..N.
    reference : ndarray, shape (R, N, 2)
        Reference positions (C3) at steps 1..N.
    leader : int
        Index of the leader robot.
    offsets : ndarray, shape (R, 2)
        World-frame offset of each follower from the leader (the leader's row is unused).
    followers : ndarray of bool, shape (R,)
        Which robots carry a C4 term.
    weights : tuple of 4 floats
        ``(goal, smooth, ref, leader)``.
    v_min, v_max, omega_max : float
        Input limits (m/s, m/s, rad/s).
    box_lo, box_hi : ndarray, shape (R, N+1, 2)
        Bounds of every planned position, m.
    heading_trust : float
        Bound on ``|phi_k - phi_bar_k|``, rad.
    obstacle_normals : list of ndarray (F_o, 2)
        Outward unit normals of each obstacle.
    obstacle_offsets : ndarray, shape (R, O, N, F_max)
        Face offsets of each obstacle pushed out by each robot's clearance at each segment (padded
        with nan), m.
    pair_dmin : ndarray, shape (R, R, N)
        Separation to aim for for each pair at each segment (upper triangle used), m.
    obstacle_soft : ndarray, shape (R, O, N)
        How much of each obstacle clearance target is margin that may be given up at a cost, m; the
        rest is a hard constraint.
    pair_soft : ndarray, shape (R, R, N)
        The same for separations, m.
    separation_normals : ndarray, shape (S, 2)
        Unit normals of the polygon circumscribing the separation disc.
    norm_faces, aux_norm_faces : int
        Directions of the polygonal norms of C1 and of C3/C4.
    aux_stride : int
        C3 and C4 are evaluated at every ``aux_stride``-th step with their weight multiplied by
        ``aux_stride`` (a coarser quadrature of the same sums, fewer rows).
    decision_band : float
        Pruning band of rule 3, m.
    midpoint : bool
        Discretise with the heading at mid-step (second order) instead of the seed's Euler step.
    """

    dt: float
    x0: FloatArray
    nominal_states: FloatArray
    nominal_inputs: FloatArray
    goal_targets: FloatArray
    reference: FloatArray
    leader: int
    offsets: FloatArray
    followers: NDArray[np.bool_]
    weights: tuple[float, float, float, float]
    v_min: float
    v_max: float
    omega_max: float
    box_lo: FloatArray
    box_hi: FloatArray
    heading_trust: float
    obstacle_normals: list[FloatArray]
    obstacle_offsets: FloatArray
    pair_dmin: FloatArray
    separation_normals: FloatArray
    obstacle_soft: FloatArray
    pair_soft: FloatArray
    norm_faces: int = 8
    aux_norm_faces: int = 4
    aux_stride: int = 1
    decision_band: float = 0.15
    midpoint: bool = False

    @property
    def n_robots(self) -> int:
        return int(self.x0.shape[0])

    @property
    def horizon(self) -> int:
        return int(self.nominal_inputs.shape[1])

    def check(self) -> None:
        """Raise :class:`ProblemDefinitionError` naming any array whose shape or value is wrong."""
        R, N = self.n_robots, self.horizon
        want = {
            "x0": (self.x0, (R, 3)),
            "nominal_states": (self.nominal_states, (R, N + 1, 3)),
            "nominal_inputs": (self.nominal_inputs, (R, N, 2)),
            "goal_targets": (self.goal_targets, (R, N, 2)),
            "reference": (self.reference, (R, N, 2)),
            "offsets": (self.offsets, (R, 2)),
            "followers": (self.followers, (R,)),
            "box_lo": (self.box_lo, (R, N + 1, 2)),
            "box_hi": (self.box_hi, (R, N + 1, 2)),
            "pair_dmin": (self.pair_dmin, (R, R, N)),
            "pair_soft": (self.pair_soft, (R, R, N)),
            "obstacle_soft": (self.obstacle_soft, (R, len(self.obstacle_normals), N)),
        }
        for name, (arr, shape) in want.items():
            if np.shape(arr) != shape:
                raise ProblemDefinitionError(
                    f"MilpProblem.{name} must have shape {shape}, got {np.shape(arr)}"
                )
            if name not in ("pair_dmin", "pair_soft") and not np.all(
                np.isfinite(np.asarray(arr, dtype=float))
            ):
                raise ProblemDefinitionError(f"MilpProblem.{name} contains NaN or infinite values")
        n_obs = len(self.obstacle_normals)
        if self.obstacle_offsets.shape[:3] != (R, n_obs, N):
            raise ProblemDefinitionError(
                f"MilpProblem.obstacle_offsets must have shape ({R}, {n_obs}, {N}, F), "
                f"got {self.obstacle_offsets.shape}"
            )
        if not (self.dt > 0 and self.v_max > 0 and self.omega_max > 0 and self.v_min <= 0):
            raise ProblemDefinitionError(
                f"need dt > 0, v_min <= 0 < v_max, omega_max > 0; got dt={self.dt}, "
                f"v=[{self.v_min}, {self.v_max}], omega_max={self.omega_max}"
            )
        if not 0 <= self.leader < R:
            raise ProblemDefinitionError(
                f"MilpProblem.leader must index one of {R} robots, got {self.leader}"
            )
        if np.any(self.box_lo > self.box_hi + 1e-12):
            bad = np.argwhere(self.box_lo > self.box_hi + 1e-12)[0]
            raise ProblemDefinitionError(f"empty position box for robot {bad[0]} at step {bad[1]}")


@dataclass(frozen=True, eq=False)
class MilpSolution:
    """Result of :func:`solve_milp`.

    Attributes
    ----------
    status : SolveStatus
    states : ndarray, shape (R, N+1, 3), or None
    inputs : ndarray, shape (R, N, 2), or None
    objective : float or None
        Objective of the returned point (constants of the norms dropped).
    message : str
    stats : dict
        ``binaries``, ``binaries_unpruned``, ``rows``, ``cols``, ``build_ms``, ``lp_ms``, ``mip_ms``,
        ``warm_start`` (1 when the fixed-binary LP was feasible), ``mip_gap``, ``nodes``.
    """

    status: SolveStatus
    states: FloatArray | None
    inputs: FloatArray | None
    objective: float | None
    message: str
    stats: dict[str, float] = field(default_factory=dict)


class _Model:
    """Sparse model under construction: columns with bounds, cost, integrality; rows as COO."""

    def __init__(self) -> None:
        self.ncol = 0
        self._lb: list[FloatArray] = []
        self._ub: list[FloatArray] = []
        self._int: list[NDArray[np.bool_]] = []
        self.cost_idx: list[IntArray] = []
        self.cost_val: list[FloatArray] = []
        self.nrow = 0
        self._r: list[IntArray] = []
        self._c: list[IntArray] = []
        self._v: list[FloatArray] = []
        self._rlo: list[FloatArray] = []
        self._rhi: list[FloatArray] = []

    def cols(
        self,
        shape: tuple[int, ...],
        lb: float | FloatArray,
        ub: float | FloatArray,
        cost: float | FloatArray = 0.0,
        integer: bool = False,
    ) -> IntArray:
        n = int(np.prod(shape))
        idx = np.arange(self.ncol, self.ncol + n, dtype=np.int64).reshape(shape)
        self.ncol += n
        self._lb.append(np.broadcast_to(np.asarray(lb, float), shape).reshape(-1).copy())
        self._ub.append(np.broadcast_to(np.asarray(ub, float), shape).reshape(-1).copy())
        self._int.append(np.full(n, integer))
        self.add_cost(idx, cost)
        return idx

    def add_cost(self, idx: IntArray, val: float | FloatArray) -> None:
        v = np.broadcast_to(np.asarray(val, float), idx.shape).reshape(-1)
        self.cost_idx.append(idx.reshape(-1))
        self.cost_val.append(v.copy())

    def rows(self, cols: IntArray, vals: FloatArray, lo: FloatArray | float, hi: FloatArray | float) -> int:
        """Add rows ``lo <= sum_j vals[i, j] x[cols[i, j]] <= hi``; ``cols`` (m, K), ``vals`` broadcastable.

        Returns the index of the first new row.
        """
        cols = np.asarray(cols, dtype=np.int64)
        m = cols.shape[0]
        if m == 0:
            return self.nrow
        cols2 = cols.reshape(m, -1)
        vals2 = np.broadcast_to(np.asarray(vals, dtype=float), cols2.shape)
        self._r.append(np.repeat(np.arange(self.nrow, self.nrow + m, dtype=np.int64), cols2.shape[1]))
        self._c.append(cols2.reshape(-1))
        self._v.append(vals2.reshape(-1))
        self._rlo.append(np.broadcast_to(np.asarray(lo, float), (m,)).copy())
        self._rhi.append(np.broadcast_to(np.asarray(hi, float), (m,)).copy())
        self.nrow += m
        return self.nrow - m

    def highs_lp(self) -> tuple[highspy.HighsLp, NDArray[np.bool_]]:
        v = np.concatenate(self._v)
        keep = v != 0.0
        A = sparse.csc_matrix(
            (v[keep], (np.concatenate(self._r)[keep], np.concatenate(self._c)[keep])),
            shape=(self.nrow, self.ncol),
        )
        A.sum_duplicates()
        cost = np.zeros(self.ncol)
        np.add.at(cost, np.concatenate(self.cost_idx), np.concatenate(self.cost_val))
        lp = highspy.HighsLp()
        lp.num_col_ = self.ncol
        lp.num_row_ = self.nrow
        lp.col_cost_ = cost
        lp.col_lower_ = np.concatenate(self._lb)
        lp.col_upper_ = np.concatenate(self._ub)
        lp.row_lower_ = np.concatenate(self._rlo)
        lp.row_upper_ = np.concatenate(self._rhi)
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp.a_matrix_.start_ = A.indptr.astype(np.int32)
        lp.a_matrix_.index_ = A.indices.astype(np.int32)
        lp.a_matrix_.value_ = A.data
        lp.a_matrix_.num_col_ = self.ncol
        lp.a_matrix_.num_row_ = self.nrow
        return lp, np.concatenate(self._int)


def _box_min_max(normals: FloatArray, lo: FloatArray, hi: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Min and max of ``n . p`` over boxes: normals (..., F, 2), lo/hi (..., 2) -> (..., F) each."""
    c = 0.5 * (lo + hi)
    h = 0.5 * (hi - lo)
    mid = np.einsum("...fd,...d->...f", normals, c) if normals.ndim > 2 else c @ normals.T
    rad = np.einsum("...fd,...d->...f", np.abs(normals), h) if normals.ndim > 2 else h @ np.abs(normals).T
    return mid - rad, mid + rad


def _norm_term(
    m: _Model,
    pos: list[tuple[IntArray, IntArray, float]],
    const: FloatArray,
    nominal: FloatArray,
    e_lo: FloatArray,
    e_hi: FloatArray,
    weight: float,
    faces: int,
) -> None:
    """Add ``weight * ||e||_K`` for ``n`` vectors ``e = sum_m s_m p_m - const`` (polygonal norm, K faces).

    ``pos`` lists ``(xcols, ycols, s_m)`` with column arrays of shape (n,); ``nominal`` (n, 2) is the
    nominal value of ``e`` and ``[e_lo, e_hi]`` (n, 2) a box that contains every reachable ``e``. The
    directions are turned to align one with the nominal; a direction that cannot be the largest
    anywhere in the box (dominated by the aligned one) gets no row.
    """
    n = const.shape[0]
    if n == 0 or weight <= 0:
        return
    ang0 = np.arctan2(nominal[:, 1], nominal[:, 0])
    ang = ang0[:, None] + 2 * np.pi * np.arange(faces)[None, :] / faces  # (n, K)
    U = np.stack([np.cos(ang), np.sin(ang)], axis=-1)  # (n, K, 2)
    # direction j is never the maximum if (u_0 - u_j) . e > 0 over the whole box
    diff = U[:, :1, :] - U  # (n, K, 2)
    mn, _ = _box_min_max(diff, e_lo, e_hi)
    need = mn <= 1e-12
    need[:, 0] = True
    T = m.cols((n,), 0.0, _INF, weight)
    ti, kj = np.nonzero(need)
    u = U[ti, kj]  # (r, 2)
    cols = [np.stack([xc[ti], yc[ti]], axis=1) for xc, yc, _ in pos]
    vals = [np.stack([s * u[:, 0], s * u[:, 1]], axis=1) for _, _, s in pos]
    m.rows(
        np.concatenate([*cols, T[ti][:, None]], axis=1),
        np.concatenate([*vals, -np.ones((len(ti), 1))], axis=1),
        -_INF,
        np.einsum("rd,rd->r", u, const[ti]),
    )


@dataclass
class _Disjunctions:
    """Big-M disjunctions being collected; binaries and slacks are numbered locally until their
    columns exist.

    Every active segment of a family (one robot-obstacle or robot-robot pair) gets a margin slack
    ``mu`` (its index: ``seg_mu``) shared by all its rows. Binary ``i`` stands for face ``z_face[i]`` at
    segment ``z_seg[i]`` of family ``z_family[i]``, in choice group ``z_group[i]``.
    """

    rows_cols: list[IntArray] = field(default_factory=list)
    rows_vals: list[FloatArray] = field(default_factory=list)
    rows_M: list[FloatArray] = field(default_factory=list)
    rows_z: list[IntArray] = field(default_factory=list)
    rows_mu: list[IntArray] = field(default_factory=list)
    rows_lo: list[FloatArray] = field(default_factory=list)
    rows_end: list[int] = field(default_factory=list)
    z_group: list[IntArray] = field(default_factory=list)
    z_warm: list[FloatArray] = field(default_factory=list)
    z_family: list[IntArray] = field(default_factory=list)
    z_seg: list[IntArray] = field(default_factory=list)
    z_face: list[IntArray] = field(default_factory=list)
    z_mu: list[IntArray] = field(default_factory=list)
    hard_cols: list[IntArray] = field(default_factory=list)
    hard_vals: list[FloatArray] = field(default_factory=list)
    hard_mu: list[IntArray] = field(default_factory=list)
    hard_lo: list[FloatArray] = field(default_factory=list)
    mu_ub: list[FloatArray] = field(default_factory=list)
    mu_key: list[tuple[tuple[str, int, int], int]] = field(default_factory=list)  # (family key, segment)
    n_z: int = 0
    n_mu: int = 0
    n_groups: int = 0
    n_families: int = 0
    n_unpruned: int = 0
    n_linear: int = 0
    infeasible: str = ""


def _add_disjunctions(
    D: _Disjunctions,
    normals: FloatArray,
    offsets: FloatArray,
    soft: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    nominal: FloatArray,
    xcols: IntArray,
    ycols: IntArray,
    sign: FloatArray,
    prune: bool,
    band: float,
    what: str,
    key: tuple[str, int, int] = ("", 0, 0),
    unpruned: frozenset[tuple[tuple[str, int, int], int]] = frozenset(),
) -> None:
    """Disjunctions "some face f holds at both ends of segment k", k = 0..N-1.

    The constrained point is ``q_k = sum_m sign[m] * p_m,k`` (one robot: ``sign = [1]``; a pair:
    ``[1, -1]``) with box ``[lo_k, hi_k]`` and nominal, each (N+1, 2). ``xcols``/``ycols`` hold the
    (M, N+1) position columns. Faces: ``normals`` (F, 2), target offsets ``offsets`` (N, F) per
    segment, of which the last ``soft[k]`` metres (the safety margin) may be given up at a cost:
    face f holds at segment k when ``normals[f] . q + mu_k >= offsets[k, f]`` at both end points,
    with ``0 <= mu_k <= soft[k]``. ``key`` names the family; segments ``(key, k)`` in ``unpruned`` keep
    every reachable face (pruning rule 3 off).
    """
    N = lo.shape[0] - 1
    F = normals.shape[0]
    mn, mx = _box_min_max(normals, lo, hi)  # (N+1, F)
    c = offsets  # (N, F) targets
    c_hard = c - soft[:, None]
    D.n_unpruned += N * F
    seg_possible = (mx[:-1] >= c_hard - 1e-12) & (mx[1:] >= c_hard - 1e-12)  # (N, F)
    proj = nominal @ normals.T
    seg_slack = np.minimum(proj[:-1], proj[1:]) - c
    if prune:
        active = ~np.any((mn[:-1] >= c - 1e-12) & (mn[1:] >= c - 1e-12), axis=1)
        keep = seg_possible.copy()
        best = np.argmax(np.where(seg_possible, seg_slack, -np.inf), axis=1)
        clear = seg_slack[np.arange(N), best] >= band
        keep[clear] = False
        keep[clear, best[clear]] = True
        near = seg_possible & (seg_slack >= -band)
        use_near = ~clear & (near.sum(axis=1) >= 1)
        keep[use_near] = near[use_near]
        for fk, k in unpruned:
            if fk == key and 0 <= k < N:
                keep[k] = seg_possible[k]
        keep &= seg_possible
    else:
        active = np.ones(N, dtype=bool)
        keep = np.ones((N, F), dtype=bool)
    nkeep = keep.sum(axis=1)
    dead = active & (nkeep == 0)
    if np.any(dead):
        k = int(np.flatnonzero(dead)[0])
        D.infeasible = f"{what}: no face reachable at segment {k} inside the position boxes"
        return
    ks, fs = np.nonzero(active[:, None] & keep)
    if len(ks) == 0:
        return
    seg_act = np.flatnonzero(active & (nkeep >= 1))
    mu_of_seg = np.full(N, -1, dtype=np.int64)
    mu_of_seg[seg_act] = D.n_mu + np.arange(len(seg_act))
    D.n_mu += len(seg_act)
    D.mu_ub.append(soft[seg_act].astype(float))
    D.mu_key.extend((key, int(k)) for k in seg_act)
    single = nkeep[ks] == 1
    multi = ~single
    D.n_linear += len(np.flatnonzero(active & (nkeep == 1)))
    # least big-M per end point and face: c_kf - min over the box of n_f . q
    M_end = (np.maximum(c - mn[:-1], 0.0), np.maximum(c - mn[1:], 0.0))
    n_multi = int(multi.sum())
    zl = np.full(len(ks), -1, dtype=np.int64)
    zl[multi] = D.n_z + np.arange(n_multi)
    if n_multi:
        seg_ids = np.flatnonzero(active & (nkeep >= 2))
        gmap = np.full(N, -1, dtype=np.int64)
        gmap[seg_ids] = D.n_groups + np.arange(len(seg_ids))
        D.n_groups += len(seg_ids)
        D.n_z += n_multi
        D.z_group.append(gmap[ks[multi]])
        D.z_family.append(np.full(n_multi, D.n_families, dtype=np.int64))
        D.z_seg.append(ks[multi].astype(np.int64))
        D.z_face.append(fs[multi].astype(np.int64))
        D.z_mu.append(mu_of_seg[ks[multi]])
        # warm start: the kept face with the largest nominal slack at both ends
        warm_best = np.argmax(np.where(keep, seg_slack, -np.inf), axis=1)
        D.z_warm.append((fs[multi] == warm_best[ks[multi]]).astype(float))
        D.n_families += 1
    for endpoint in (0, 1):
        kk = ks + endpoint
        cols_xy = np.concatenate([xcols[:, kk].T, ycols[:, kk].T], axis=1)  # (n, 2M)
        vals_xy = np.concatenate([normals[fs, 0:1] * sign[None, :], normals[fs, 1:2] * sign[None, :]], axis=1)
        rhs = c[ks, fs]
        mus = mu_of_seg[ks]
        if np.any(single):
            D.hard_cols.append(cols_xy[single])
            D.hard_vals.append(vals_xy[single])
            D.hard_mu.append(mus[single])
            D.hard_lo.append(rhs[single])
        if n_multi:
            Mk = M_end[endpoint][ks[multi], fs[multi]]
            D.rows_cols.append(cols_xy[multi])
            D.rows_vals.append(vals_xy[multi])
            D.rows_M.append(Mk)
            D.rows_z.append(zl[multi])
            D.rows_mu.append(mus[multi])
            D.rows_lo.append(rhs[multi] - Mk)
            D.rows_end.append(endpoint)


def _sum_rows(Z: IntArray, groups: IntArray, n_groups: int) -> tuple[IntArray, FloatArray]:
    """Columns and values of the rows ``sum of a group's binaries >= 1``, padded to equal width."""
    order = np.argsort(groups, kind="stable")
    g = groups[order]
    counts = np.bincount(g, minlength=n_groups)
    width = int(counts.max())
    cols = np.full((n_groups, width), -1, dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    cols[g, np.arange(len(g)) - starts[g]] = Z[order]
    vals = (cols >= 0).astype(float)
    cols = np.where(cols >= 0, cols, Z[0])  # padding: a real column with coefficient 0 (dropped)
    return cols, vals


@dataclass
class _Layout:
    """Column indices of the model's variables and the bookkeeping of its binaries."""

    X: IntArray
    Y: IntArray
    PHI: IntArray
    VP: IntArray
    VN: IntArray
    WP: IntArray
    WN: IntArray
    Z: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    SIG: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))  # margin slack per segment
    z_group: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    z_family: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    z_seg: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    z_face: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    z_warm: FloatArray = field(default_factory=lambda: np.zeros(0))
    z_rows: IntArray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))
    z_M: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    z_mu: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    mu_ub: FloatArray = field(default_factory=lambda: np.zeros(0))
    mu_key: list[tuple[tuple[str, int, int], int]] = field(default_factory=list)
    dyn_x: IntArray = field(default_factory=lambda: np.zeros((0, 0), dtype=np.int64))  # rows (R, N)
    dyn_y: IntArray = field(default_factory=lambda: np.zeros((0, 0), dtype=np.int64))


def _extract(sol: FloatArray, L: _Layout) -> tuple[FloatArray, FloatArray]:
    states = np.stack([sol[L.X], sol[L.Y], sol[L.PHI]], axis=-1)
    inputs = np.stack([sol[L.VP] - sol[L.VN], sol[L.WP] - sol[L.WN]], axis=-1)
    return states, inputs


def build_model(
    problem: MilpProblem,
    prune: bool = True,
    unpruned: frozenset[tuple[tuple[str, int, int], int]] = frozenset(),
) -> tuple[_Model, _Layout, _Disjunctions]:
    """The MILP of ``problem`` as a sparse model (see the module docstring for the formulation)."""
    problem.check()
    p = problem
    R, N = p.n_robots, p.horizon
    dt = p.dt
    w_goal, w_smooth, w_ref, w_leader = p.weights
    m = _Model()
    nom = p.nominal_states
    # --- states and split inputs ----------------------------------------------------------------
    X = m.cols((R, N + 1), p.box_lo[:, :, 0], p.box_hi[:, :, 0])
    Y = m.cols((R, N + 1), p.box_lo[:, :, 1], p.box_hi[:, :, 1])
    phi_lo = nom[:, :, 2] - p.heading_trust
    phi_hi = nom[:, :, 2] + p.heading_trust
    phi_lo[:, 0] = phi_hi[:, 0] = p.x0[:, 2]
    PHI = m.cols((R, N + 1), phi_lo, phi_hi)
    smooth = w_smooth * dt
    VP = m.cols((R, N), 0.0, p.v_max, smooth)
    VN = m.cols((R, N), 0.0, -p.v_min, smooth)
    WP = m.cols((R, N), 0.0, p.omega_max, smooth)
    WN = m.cols((R, N), 0.0, p.omega_max, smooth)
    # --- dynamics (equalities) -----------------------------------------------------------------
    k0 = np.s_[:, :-1]
    k1 = np.s_[:, 1:]
    one = np.ones((R, N))
    cx, cy = _dynamics_coefficients(
        dt, nom[:, :-1, 2], p.nominal_inputs[:, :, 0], p.nominal_inputs[:, :, 1], p.midpoint
    )
    rx = m.rows(
        np.stack([X[k1], X[k0], VP, VN, PHI[k0], WP, WN], -1).reshape(-1, 7),
        np.stack([one, -one, cx[0], -cx[0], cx[1], cx[2], -cx[2]], -1).reshape(-1, 7),
        cx[3].reshape(-1),
        cx[3].reshape(-1),
    )
    ry = m.rows(
        np.stack([Y[k1], Y[k0], VP, VN, PHI[k0], WP, WN], -1).reshape(-1, 7),
        np.stack([one, -one, cy[0], -cy[0], cy[1], cy[2], -cy[2]], -1).reshape(-1, 7),
        cy[3].reshape(-1),
        cy[3].reshape(-1),
    )
    m.rows(
        np.stack([PHI[k1], PHI[k0], WP, WN], -1).reshape(-1, 4),
        np.stack([one, -one, -dt * one, dt * one], -1).reshape(-1, 4),
        0.0,
        0.0,
    )
    # --- cost terms ------------------------------------------------------------------------------
    blo, bhi = p.box_lo[:, 1:], p.box_hi[:, 1:]
    xs, ys = X[k1].reshape(-1), Y[k1].reshape(-1)
    nxy = nom[:, 1:, :2].reshape(-1, 2)
    tg = p.goal_targets.reshape(-1, 2)
    _norm_term(
        m,
        [(xs, ys, 1.0)],
        tg,
        nxy - tg,
        blo.reshape(-1, 2) - tg,
        bhi.reshape(-1, 2) - tg,
        w_goal,
        p.norm_faces,
    )
    # C3 and C4 (the small seed weights) at every aux_stride-th step with the weight scaled to match.
    ks = np.arange(p.aux_stride - 1, N, p.aux_stride)  # step indices 1..N -> columns ks + 1
    w_aux = float(p.aux_stride)
    rf = p.reference[:, ks].reshape(-1, 2)
    xs_a, ys_a = X[:, ks + 1].reshape(-1), Y[:, ks + 1].reshape(-1)
    nxy_a = nom[:, ks + 1, :2].reshape(-1, 2)
    _norm_term(
        m,
        [(xs_a, ys_a, 1.0)],
        rf,
        nxy_a - rf,
        p.box_lo[:, ks + 1].reshape(-1, 2) - rf,
        p.box_hi[:, ks + 1].reshape(-1, 2) - rf,
        w_ref * w_aux,
        p.aux_norm_faces,
    )
    fol = np.flatnonzero(p.followers)
    if w_leader > 0 and len(fol):
        Lr = p.leader
        K = len(ks)
        off = np.repeat(p.offsets[fol][:, None, :], K, axis=1).reshape(-1, 2)
        xf, yf = X[fol][:, ks + 1].reshape(-1), Y[fol][:, ks + 1].reshape(-1)
        xl = np.repeat(X[Lr : Lr + 1, ks + 1], len(fol), 0).reshape(-1)
        yl = np.repeat(Y[Lr : Lr + 1, ks + 1], len(fol), 0).reshape(-1)
        nom_e = (nom[fol][:, ks + 1, :2] - nom[Lr : Lr + 1, ks + 1, :2]).reshape(-1, 2) - off
        e_lo = (p.box_lo[fol][:, ks + 1] - p.box_hi[Lr : Lr + 1, ks + 1]).reshape(-1, 2) - off
        e_hi = (p.box_hi[fol][:, ks + 1] - p.box_lo[Lr : Lr + 1, ks + 1]).reshape(-1, 2) - off
        _norm_term(
            m, [(xf, yf, 1.0), (xl, yl, -1.0)], off, nom_e, e_lo, e_hi, w_leader * w_aux, p.aux_norm_faces
        )
    # --- disjunctions: obstacles and pairs -----------------------------------------------------
    D = _Disjunctions()
    one_sign = np.array([1.0])
    for r in range(R):
        for o, normals in enumerate(p.obstacle_normals):
            offs = p.obstacle_offsets[r, o, :, : normals.shape[0]]
            _add_disjunctions(
                D,
                normals,
                offs,
                p.obstacle_soft[r, o],
                p.box_lo[r],
                p.box_hi[r],
                nom[r, :, :2],
                X[r : r + 1],
                Y[r : r + 1],
                one_sign,
                prune,
                p.decision_band,
                f"robot {r} / obstacle {o}",
                ("obstacle", r, o),
                unpruned,
            )
            if D.infeasible:
                return m, _Layout(X, Y, PHI, VP, VN, WP, WN), D
    S = p.separation_normals
    pair_sign = np.array([1.0, -1.0])
    for i in range(R):
        for j in range(i + 1, R):
            _add_disjunctions(
                D,
                S,
                np.repeat(p.pair_dmin[i, j][:, None], S.shape[0], 1),
                p.pair_soft[i, j],
                p.box_lo[i] - p.box_hi[j],
                p.box_hi[i] - p.box_lo[j],
                nom[i, :, :2] - nom[j, :, :2],
                np.stack([X[i], X[j]]),
                np.stack([Y[i], Y[j]]),
                pair_sign,
                prune,
                p.decision_band,
                f"robots {i} and {j}",
                ("pair", i, j),
                unpruned,
            )
            if D.infeasible:
                return m, _Layout(X, Y, PHI, VP, VN, WP, WN), D
    layout = _Layout(X, Y, PHI, VP, VN, WP, WN)
    if D.n_mu == 0:
        layout.dyn_x = rx + np.arange(R * N).reshape(R, N)
        layout.dyn_y = ry + np.arange(R * N).reshape(R, N)
        return m, layout, D
    MU = m.cols((D.n_mu,), 0.0, np.concatenate(D.mu_ub), _MARGIN_COST)
    for hc, hv, hm, hl in zip(D.hard_cols, D.hard_vals, D.hard_mu, D.hard_lo, strict=True):
        m.rows(
            np.concatenate([hc, MU[hm][:, None]], 1), np.concatenate([hv, np.ones((len(hm), 1))], 1), hl, _INF
        )
    if D.n_z:
        Z = m.cols((D.n_z,), 0.0, 1.0, 0.0, integer=True)
        z_group = np.concatenate(D.z_group)
        z_rows = np.zeros((D.n_z, 2), dtype=np.int64)
        z_M = np.zeros((D.n_z, 2))
        for rc, rv, rM, rz, rmu, rl, end in zip(
            D.rows_cols, D.rows_vals, D.rows_M, D.rows_z, D.rows_mu, D.rows_lo, D.rows_end, strict=True
        ):
            # n . q - M z + mu >= c - M: inactive for z = 0, the face itself for z = 1
            r0 = m.rows(
                np.concatenate([rc, Z[rz][:, None], MU[rmu][:, None]], 1),
                np.concatenate([rv, -rM[:, None], np.ones((len(rz), 1))], 1),
                rl,
                _INF,
            )
            z_rows[rz, end] = r0 + np.arange(len(rz))
            z_M[rz, end] = rM
        cols, vals = _sum_rows(Z, z_group, D.n_groups)
        m.rows(cols, vals, 1.0, _INF)
        layout = _Layout(
            X,
            Y,
            PHI,
            VP,
            VN,
            WP,
            WN,
            Z,
            MU,
            z_group,
            np.concatenate(D.z_family),
            np.concatenate(D.z_seg),
            np.concatenate(D.z_face),
            np.concatenate(D.z_warm),
            z_rows,
            z_M,
            np.concatenate(D.z_mu),
            np.concatenate(D.mu_ub),
            list(D.mu_key),
        )
    else:
        layout = _Layout(
            X, Y, PHI, VP, VN, WP, WN, SIG=MU, mu_ub=np.concatenate(D.mu_ub), mu_key=list(D.mu_key)
        )
    layout.dyn_x = rx + np.arange(R * N).reshape(R, N)
    layout.dyn_y = ry + np.arange(R * N).reshape(R, N)
    return m, layout, D


def _dynamics_coefficients(
    dt: float, phi: FloatArray, v: FloatArray, w: FloatArray, midpoint: bool
) -> tuple[
    tuple[FloatArray, FloatArray, FloatArray, FloatArray],
    tuple[FloatArray, FloatArray, FloatArray, FloatArray],
]:
    """Coefficients of the linearised position rows around ``(phi, v, w)`` (R, N each).

    With ``psi = phi + dt w / 2`` (midpoint) or ``psi = phi`` (Euler) the rows read::

        x+ - x - dt cos(psi) v + dt v_bar sin(psi) (phi + c dt omega / 2)
            = dt v_bar sin(psi) (phi_bar + c dt w_bar / 2)
        y+ - y - dt sin(psi) v - dt v_bar cos(psi) (phi + c dt omega / 2)
            = -dt v_bar cos(psi) (phi_bar + c dt w_bar / 2)

    with ``c`` = 1 for midpoint, 0 for Euler. Returns, for the x and the y row, the coefficients of
    ``v``, ``phi`` and ``omega`` and the right-hand side.
    """
    c = 0.5 * dt if midpoint else 0.0
    psi = phi + c * w
    cp, sp = np.cos(psi), np.sin(psi)
    arg = phi + c * w
    x_row = (-dt * cp, dt * v * sp, dt * v * sp * c, dt * v * sp * arg)
    y_row = (-dt * sp, -dt * v * cp, -dt * v * cp * c, -dt * v * cp * arg)
    return x_row, y_row


def _relinearise(
    h: highspy.Highs, L: _Layout, p: MilpProblem, phi: FloatArray, v_bar: FloatArray, w_bar: FloatArray
) -> None:
    """Move the linearisation of the dynamics rows to headings ``phi`` (R, N+1), speeds ``v_bar`` and
    turn rates ``w_bar`` (R, N), in place: only coefficients, right-hand sides and heading bounds
    change, so HiGHS keeps its basis."""
    cx, cy = _dynamics_coefficients(p.dt, phi[:, :-1], v_bar, w_bar, p.midpoint)
    rows_x, rows_y = L.dyn_x.reshape(-1), L.dyn_y.reshape(-1)
    cols = (L.VP.reshape(-1), L.VN.reshape(-1), L.PHI[:, :-1].reshape(-1), L.WP.reshape(-1), L.WN.reshape(-1))
    for rows, co in ((rows_x, cx), (rows_y, cy)):
        cv, cph, cw = (a.reshape(-1) for a in co[:3])
        for i, r in enumerate(rows):
            ri = int(r)
            h.changeCoeff(ri, int(cols[0][i]), float(cv[i]))
            h.changeCoeff(ri, int(cols[1][i]), -float(cv[i]))
            h.changeCoeff(ri, int(cols[2][i]), float(cph[i]))
            if p.midpoint:
                h.changeCoeff(ri, int(cols[3][i]), float(cw[i]))
                h.changeCoeff(ri, int(cols[4][i]), -float(cw[i]))
        rhs = co[3].reshape(-1)
        h.changeRowsBounds(len(rows), rows.astype(np.int32), rhs, rhs)  # type: ignore[attr-defined]
    phc = L.PHI[:, 1:].reshape(-1)
    h.changeColsBounds(
        len(phc),
        phc.astype(np.int32),
        (phi[:, 1:] - p.heading_trust).reshape(-1),
        (phi[:, 1:] + p.heading_trust).reshape(-1),
    )


def model_error(p: MilpProblem, states: FloatArray, inputs: FloatArray) -> float:
    """Largest distance between planned positions and the exact Euler rollout of the planned inputs, m."""
    from .dynamics import rollout

    exact = rollout(p.x0, inputs, p.dt, midpoint=p.midpoint)
    return float(np.abs(exact[:, :, :2] - states[:, :, :2]).max())


class Improve(str, Enum):
    """How :func:`solve_milp` improves on the warm-start LP within the time limit."""

    LOCAL = "local"  # dual-guided neighbourhood search over the binaries (hot-started LP re-solves)
    HIGHS = "highs"  # HiGHS branch-and-cut with the LP answer as incumbent
    NONE = "none"  # return the warm-start LP


def _use_threads(h: highspy.Highs, threads: int) -> None:
    """Run ``h`` on ``threads`` threads.

    HiGHS runs every instance of a process on one global thread scheduler, made by the first run; an
    instance that asks for another number of threads then fails (``kError``, model status
    ``kNotset``: no solution at all). That happens after any other HiGHS user in the process (a test's
    reference solve, a tool) ran with its default, so the scheduler is reset to ``threads`` first.
    Nothing in this stack runs HiGHS concurrently with a solve in the same process.
    """
    n = int(h.getThreadSchedulerNumThreads())
    if n not in (0, threads):
        h.resetGlobalScheduler(True)
    h.setOptionValue("threads", threads)


class _FixedBinarySearch:
    """LP re-solves of one model with every disjunction fixed to one face (HiGHS keeps the basis).

    ``assign[g]`` is the binary chosen in group ``g``; all others are fixed to 0.
    """

    def __init__(self, h: highspy.Highs, L: _Layout, n_groups: int, row_lower: FloatArray) -> None:
        self.h = h
        self.L = L
        self.nz = len(L.Z)
        self.n_groups = n_groups
        self.row_lower = row_lower
        order = np.argsort(L.z_group, kind="stable")
        counts = np.bincount(L.z_group, minlength=n_groups)
        self.members = np.split(order, np.cumsum(counts)[:-1]) if n_groups else []
        first = np.array([mem[0] for mem in self.members], dtype=np.int64)
        self.group_family = L.z_family[first]
        self.group_seg = L.z_seg[first]
        self.by_family: dict[int, dict[int, int]] = {}
        for g in range(n_groups):
            self.by_family.setdefault(int(self.group_family[g]), {})[int(self.group_seg[g])] = g
        self.assign = np.zeros(n_groups, dtype=np.int64)
        self.obj = math.inf
        self.sol: FloatArray | None = None
        self.duals: FloatArray | None = None
        self.row_value: FloatArray | None = None
        self.lp_solves = 0
        self.lin: tuple[FloatArray, FloatArray, FloatArray] = (
            np.zeros((0, 0)),
            np.zeros((0, 0)),
            np.zeros((0, 0)),
        )
        self.unprune_needed: set[tuple[tuple[str, int, int], int]] = set()
        self.deadline = math.inf  # wall-clock (perf_counter) limit of every LP solve

    def set_assignment(self, assign: NDArray[np.int64]) -> None:
        z = np.zeros(self.nz)
        z[assign] = 1.0
        self.h.changeColsBounds(self.nz, self.L.Z.astype(np.int32), z, z)
        self.assign = assign.copy()

    def solve(self) -> bool:
        """Re-solve the LP within what remains of the deadline; False when not solved to optimality."""
        left = self.deadline - time.perf_counter()
        if left <= 1e-4:
            return False
        self.h.setOptionValue("time_limit", left)
        self.h.run()
        self.lp_solves += 1
        if self.h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
            return False
        sol = self.h.getSolution()
        self.sol = np.asarray(sol.col_value, dtype=float)
        self.duals = np.asarray(sol.row_dual, dtype=float)
        self.row_value = np.asarray(sol.row_value, dtype=float)
        self.obj = float(self.h.getInfo().objective_function_value)
        return True

    def warm_assignment(self) -> NDArray[np.int64]:
        warm = np.flatnonzero(self.L.z_warm > 0.5)
        assign = np.zeros(self.n_groups, dtype=np.int64)
        assign[self.L.z_group[warm]] = warm
        return assign

    def repair(self, rounds: int, deadline: float) -> bool:
        """Elastic repair: let every margin slack grow past the margin (into the hard constraint) and
        move each group whose hard constraint that needed to its face with the most slack."""
        L = self.L
        nmu = len(L.SIG)
        cols = L.SIG.astype(np.int32)
        for _ in range(rounds):
            if time.perf_counter() > deadline:
                return False
            # while repairing, slack is priced far above every real cost, so it is used only where the
            # hard constraints cannot be met otherwise
            self.h.changeColsBounds(nmu, cols, np.zeros(nmu), np.full(nmu, _INF))
            self.h.changeColsCost(nmu, cols, np.full(nmu, _ELASTIC_COST))
            ok = self.solve()
            self.h.changeColsBounds(nmu, cols, np.zeros(nmu), L.mu_ub)
            self.h.changeColsCost(nmu, cols, np.full(nmu, _MARGIN_COST))
            if not ok or self.sol is None or self.row_value is None:
                return False
            mu = self.sol[L.SIG]
            over = mu > L.mu_ub + 1e-7
            # every violated disjunction is a candidate for a rebuild without pruning rule 3
            self.unprune_needed |= {L.mu_key[i] for i in np.flatnonzero(over)}
            linked = np.zeros(nmu, dtype=bool)
            linked[L.z_mu] = True
            bad = np.unique(L.z_group[over[L.z_mu]])
            if np.any(over & ~linked) or len(bad) == 0:
                return False  # a single-face disjunction is violated: only a rebuild can help
            zv = np.zeros(self.nz)
            zv[self.assign] = 1.0
            slack = (
                self.row_value[L.z_rows]
                - self.row_lower[L.z_rows]
                - mu[L.z_mu][:, None]
                - L.z_M * (1.0 - zv[:, None])
            ).min(axis=1)
            assign = self.assign.copy()
            for g in bad:
                mem = self.members[g]
                best = int(mem[int(np.argmax(slack[mem]))])
                # move the whole run of consecutive segments that shares g's face: at a corner or
                # between two robots the face changes along a stretch, not at one segment
                for gg, z in self._run(int(g), int(L.z_face[best]), assign):
                    assign[gg] = z
            self.set_assignment(assign)
            if self.solve():
                return True
        return False

    def _run(self, g: int, f_new: int, assign: NDArray[np.int64]) -> list[tuple[int, int]]:
        """``g`` and its consecutive neighbours in the same family that have g's current face and can
        take ``f_new``, each with its binary for ``f_new``."""
        L = self.L
        f_cur = int(L.z_face[assign[g]])
        fam = self.by_family[int(self.group_family[g])]
        k = int(self.group_seg[g])
        out = [(g, self._binary(g, f_new))]
        for step in (1, -1):
            kk = k + step
            while kk in fam:
                g2 = fam[kk]
                if int(L.z_face[assign[g2]]) != f_cur:
                    break
                z2 = self._binary(g2, f_new)
                if z2 < 0:
                    break
                out.append((g2, z2))
                kk += step
        return [(gg, z) for gg, z in out if z >= 0]

    def _binary(self, g: int, face: int) -> int:
        """The binary of group ``g`` for ``face``, or -1 when that face was pruned there."""
        for z in self.members[g]:
            if int(self.L.z_face[z]) == face:
                return int(z)
        return -1

    def refine(self, p: MilpProblem, iterations: int, tol: float, deadline: float) -> float:
        """Sequential convex programming: re-linearise the dynamics around the current answer and
        re-solve (binaries kept), until the exact rollout of its inputs is within ``tol`` (m) of its
        positions. A re-solve that fails restores the previous linearisation and answer. Returns the
        final model error, m."""
        assert self.sol is not None
        st, inp = _extract(self.sol, self.L)
        err = model_error(p, st, inp)
        for _ in range(iterations):
            if err <= tol or time.perf_counter() >= deadline:
                break
            saved = (self.sol, self.duals, self.row_value, self.obj, self.h.getBasis())
            prev_phi, prev_v, prev_w = self.lin
            _relinearise(self.h, self.L, p, st[:, :, 2], inp[:, :, 0], inp[:, :, 1])
            if not self.solve():
                _relinearise(self.h, self.L, p, prev_phi, prev_v, prev_w)
                self.sol, self.duals, self.row_value, self.obj, basis = saved
                self.h.setBasis(basis)
                break
            self.lin = (st[:, :, 2].copy(), inp[:, :, 0].copy(), inp[:, :, 1].copy())
            st, inp = _extract(self.sol, self.L)
            err = model_error(p, st, inp)
        return err

    def binding(self) -> NDArray[np.int64]:
        """Groups whose chosen face carries a non-zero dual, most binding first."""
        assert self.duals is not None
        d = np.abs(self.duals[self.L.z_rows[self.assign]]).sum(axis=1)
        idx = np.flatnonzero(d > 1e-7)
        return idx[np.argsort(-d[idx])]

    def _moves(self, g: int) -> list[list[tuple[int, int]]]:
        """Candidate reassignments for group ``g``: each alternative face on g alone, and on the run of
        consecutive segments of the same family that share g's current face (forwards, backwards)."""
        L = self.L
        cur = int(self.assign[g])
        f_cur = int(L.z_face[cur])
        fam = self.by_family[int(self.group_family[g])]
        k = int(self.group_seg[g])
        out: list[list[tuple[int, int]]] = []
        for alt in self.members[g]:
            f_alt = int(L.z_face[alt])
            if f_alt == f_cur:
                continue
            out.append([(g, int(alt))])
            for step in (1, -1):
                run = [(g, int(alt))]
                kk = k + step
                while kk in fam:
                    g2 = fam[kk]
                    if int(L.z_face[self.assign[g2]]) != f_cur:
                        break
                    alt2 = [int(z) for z in self.members[g2] if int(L.z_face[z]) == f_alt]
                    if not alt2:
                        break
                    run.append((g2, alt2[0]))
                    kk += step
                if len(run) > 1:
                    out.append(run)
        return out

    def local_search(self, deadline: float, max_solves: int, max_groups: int = 6) -> bool:
        """Greedy first-improvement search with at most ``max_solves`` LP solves (deterministic unless
        the deadline comes first); True when no disjunction is binding (proved optimal)."""
        tried: set[tuple[tuple[int, int], ...]] = set()
        budget = self.lp_solves + max_solves
        while time.perf_counter() < deadline and self.lp_solves < budget:
            bind = self.binding()
            if len(bind) == 0:
                return True
            improved = False
            basis = self.h.getBasis()
            best_obj, best_assign, best = self.obj, self.assign.copy(), (self.sol, self.duals, self.row_value)
            for g in bind[:max_groups]:
                for move in self._moves(int(g)):
                    key = tuple(sorted(move))
                    if key in tried:
                        continue
                    tried.add(key)
                    if time.perf_counter() >= deadline or self.lp_solves >= budget:
                        break
                    cand = best_assign.copy()
                    for gg, z in move:
                        cand[gg] = z
                    self.set_assignment(cand)
                    if self.solve() and self.obj < best_obj - 1e-7 * (1.0 + abs(best_obj)):
                        improved = True
                        break
                    self.set_assignment(best_assign)
                    self.h.setBasis(basis)
                    self.obj = best_obj
                    self.sol, self.duals, self.row_value = best
                if improved or time.perf_counter() >= deadline or self.lp_solves >= budget:
                    break
            if not improved:
                return False
        return False


def solve_milp(
    problem: MilpProblem,
    *,
    time_limit: float,
    improve: Improve | str = Improve.LOCAL,
    improve_time_limit: float | None = None,
    improve_deadline: float | None = None,
    warm_start: bool = True,
    prune: bool = True,
    threads: int = 1,
    mip_rel_gap: float = 1e-3,
    scp_iterations: int = 2,
    scp_tolerance: float = 0.003,
    improve_max_solves: int = 12,
    last_resort: bool = True,
    deterministic: bool = False,
    lp_iteration_limit: int = 20000,
    node_limit: int = 200,
) -> MilpSolution:
    """Build and solve one replan's MILP.

    Parameters
    ----------
    problem : MilpProblem
    time_limit : float
        Wall-clock limit for the whole call (build, LP and improvement), s.
    improve : Improve
        ``local`` (default): dual-guided neighbourhood search over the binaries, each candidate an LP
        re-solve hot-started from the current basis; ``highs``: HiGHS branch-and-cut with the
        warm-start answer as incumbent; ``none``: the warm-start LP only.
    improve_time_limit : float, optional
        Limit of the improvement phase alone, s (within ``time_limit``).
    improve_deadline : float, optional
        ``time.perf_counter()`` value at which the improvement stops in any case (the caller's whole
        replan budget for it): when the build and the LP took long, the improvement gets less time.
    warm_start : bool
        Solve the LP with every disjunction fixed to the nominal's best face first (repairing it with
        elastic slacks when infeasible). Without it the MILP goes straight to HiGHS branch-and-cut
        (the baseline the benchmark compares against).
    prune : bool
        Apply the pruning rules of the module docstring.
    threads : int
        HiGHS threads.
    mip_rel_gap : float
        Relative gap at which HiGHS's branch-and-cut stops.
    scp_iterations : int
        Re-linearisations of the dynamics around the answer (sequential convex programming) after the
        warm start and after the improvement. Without them an LP may exploit the linearisation, e.g.
        "slide" a robot sideways while its speed is zero.
    scp_tolerance : float
        Model error (planned positions against the exact rollout of the planned inputs) at which
        re-linearising stops, m.
    improve_max_solves : int
        LP solves the local search may make (it also stops at the time limit).
    last_resort : bool
        When the warm start cannot be repaired, let HiGHS branch-and-cut search for any feasible
        point in the remaining time (False: report ``INFEASIBLE`` at once, so that the caller can
        retry with less pruning).
    deterministic : bool
        Ignore every wall-clock limit (``time_limit``, ``improve_time_limit``, ``improve_deadline``)
        and bound the work instead: ``lp_iteration_limit`` simplex iterations per LP solve,
        ``node_limit`` branch-and-bound nodes, and the counts above (repair rounds, LP solves of the
        local search, re-linearisations). The same problem then gives the same answer on any machine.
    lp_iteration_limit : int
        Simplex iterations per LP solve in deterministic mode.
    node_limit : int
        Branch-and-bound nodes of HiGHS's branch-and-cut in deterministic mode.

    Returns
    -------
    MilpSolution
        ``OPTIMAL`` when optimality of the (pruned) MILP is proved: by HiGHS, or because no binaries
        were left, or because the LP optimum with every disjunction fixed has zero duals on all of
        their rows (it then solves the relaxation without those rows, a lower bound for every choice);
        ``FEASIBLE`` when a feasible point is known but not proved optimal by the limit;
        ``INFEASIBLE`` when the problem has no solution (or pruning found a disjunction with no
        reachable face); ``NO_SOLUTION`` when the limit came first.
    """
    t_start = time.perf_counter()
    if deterministic:
        time_limit, improve_time_limit, improve_deadline = math.inf, None, None
    deadline = t_start + time_limit
    improve = Improve(improve)

    def left() -> float:
        return deadline - time.perf_counter()

    unpruned: frozenset[tuple[tuple[str, int, int], int]] = frozenset()
    lp_ms = 0.0
    solves = 0
    ok = False
    search: _FixedBinarySearch | None = None
    for rebuild in range(2):
        t_b = time.perf_counter()
        m, L, D = build_model(problem, prune, unpruned)
        stats: dict[str, float] = {
            "binaries_unpruned": float(D.n_unpruned),
            "linear_disjunctions": float(D.n_linear),
            "build_ms": (time.perf_counter() - t_b) * 1e3,
            "rows": float(m.nrow),
            "cols": float(m.ncol),
            "binaries": float(D.n_z),
            "improve_ms": 0.0,
            "warm_start": 0.0,
            "rebuilds": float(rebuild),
        }
        if D.infeasible:
            return MilpSolution(SolveStatus.INFEASIBLE, None, None, None, D.infeasible, stats)
        lp, _integ = m.highs_lp()
        h = highspy.Highs()
        h.setOptionValue("output_flag", False)
        _use_threads(h, int(threads))
        h.setOptionValue("mip_rel_gap", float(mip_rel_gap))
        h.setOptionValue("time_limit", max(1e-3, left()))
        if deterministic:
            h.setOptionValue("simplex_iteration_limit", int(lp_iteration_limit))
            h.setOptionValue("mip_max_nodes", int(node_limit))
        h.passModel(lp)
        if not warm_start and D.n_z:
            break
        t_lp = time.perf_counter()
        search = _FixedBinarySearch(h, L, D.n_groups, np.asarray(lp.row_lower_, dtype=float))
        search.deadline = deadline
        search.lin = (
            problem.nominal_states[:, :, 2].copy(),
            problem.nominal_inputs[:, :, 0].copy(),
            problem.nominal_inputs[:, :, 1].copy(),
        )
        search.set_assignment(search.warm_assignment())
        ok = search.solve() or search.repair(rounds=3, deadline=deadline)
        lp_ms += (time.perf_counter() - t_lp) * 1e3
        solves += search.lp_solves
        if ok or not search.unprune_needed or (not deterministic and left() < 0.25 * time_limit):
            break
        # A face that pruning made the only choice cannot be satisfied: rebuild with those
        # disjunctions (and their neighbours along the horizon) keeping every reachable face.
        unpruned = frozenset(
            unpruned | {(key, k + d) for key, k in search.unprune_needed for d in (-1, 0, 1)}
        )
    stats["lp_ms"] = lp_ms
    earlier = solves - (search.lp_solves if search is not None else 0)  # solves of discarded builds
    stats["lp_solves"] = float(solves)
    nz = D.n_z

    def done(status: SolveStatus, sol: FloatArray, obj: float, msg: str) -> MilpSolution:
        st, inp = _extract(sol, L)
        return MilpSolution(status, st, inp, obj, msg, stats)

    Zc = L.Z.astype(np.int32)
    incumbent: FloatArray | None = None
    inc_obj = math.inf
    if search is not None:
        if ok and search.sol is not None:
            stats["repaired"] = 1.0 if solves > 1 else 0.0
            stats["model_error_mm"] = 1e3 * search.refine(problem, scp_iterations, scp_tolerance, deadline)
            incumbent, inc_obj = search.sol.copy(), search.obj
            stats["warm_start"] = 1.0
        elif not last_resort or nz == 0:
            return MilpSolution(
                SolveStatus.INFEASIBLE,
                None,
                None,
                None,
                "warm start infeasible and not repairable with the kept faces",
                stats,
            )
    t_imp = time.perf_counter()
    imp_deadline = deadline if improve_time_limit is None else min(deadline, t_imp + improve_time_limit)
    if improve_deadline is not None:
        imp_deadline = min(imp_deadline, improve_deadline)
    if search is not None and incumbent is not None and improve is not Improve.HIGHS:
        proved = nz == 0
        if improve is Improve.LOCAL and nz:
            obj0 = search.obj
            proved = search.local_search(imp_deadline, improve_max_solves)
            if search.obj < obj0:
                stats["model_error_mm"] = 1e3 * search.refine(
                    problem, scp_iterations, scp_tolerance, deadline
                )
        stats["improve_ms"] = (time.perf_counter() - t_imp) * 1e3
        stats["lp_solves"] = float(earlier + search.lp_solves)
        assert search.sol is not None
        if proved:
            why = (
                "optimal: LP, no binaries left after pruning"
                if nz == 0
                else "optimal: no disjunction binding at the LP optimum"
            )
            return done(SolveStatus.OPTIMAL, search.sol, search.obj, why)
        return done(
            SolveStatus.FEASIBLE,
            search.sol,
            search.obj,
            f"feasible: {improve.value} improvement stopped ({search.lp_solves} LP solves)",
        )
    # HiGHS branch-and-cut: the improvement step, the baseline without warm start, or the last resort
    # when the warm start could not be repaired.
    if left() <= 1e-3:
        if incumbent is not None:
            return done(SolveStatus.FEASIBLE, incumbent, inc_obj, "warm-start LP (no time left)")
        return MilpSolution(
            SolveStatus.NO_SOLUTION, None, None, None, "time limit before branch-and-cut", stats
        )
    h.changeColsBounds(nz, Zc, np.zeros(nz), np.ones(nz))
    h.changeColsIntegrality(nz, Zc, np.full(nz, highspy.HighsVarType.kInteger))
    if incumbent is not None:
        sol = highspy.HighsSolution()
        sol.col_value = incumbent
        sol.value_valid = True
        h.setSolution(sol)
    lim = left() if incumbent is None else max(1e-3, imp_deadline - time.perf_counter())
    h.setOptionValue("time_limit", max(1e-3, lim))
    h.run()
    stats["improve_ms"] = (time.perf_counter() - t_imp) * 1e3
    info = h.getInfo()
    stats["nodes"] = float(info.mip_node_count)
    stats["mip_gap"] = float(info.mip_gap)
    ms = h.getModelStatus()
    if int(info.primal_solution_status) == 2:
        sol_v = np.asarray(h.getSolution().col_value, dtype=float)
        obj = float(info.objective_function_value)
        if ms == highspy.HighsModelStatus.kOptimal:
            return done(SolveStatus.OPTIMAL, sol_v, obj, "MILP optimal (HiGHS)")
        return done(SolveStatus.FEASIBLE, sol_v, obj, f"HiGHS stopped: {h.modelStatusToString(ms)}")
    if incumbent is not None:
        return done(
            SolveStatus.FEASIBLE, incumbent, inc_obj, f"HiGHS stopped ({h.modelStatusToString(ms)}); LP kept"
        )
    status = SolveStatus.INFEASIBLE if ms == highspy.HighsModelStatus.kInfeasible else SolveStatus.NO_SOLUTION
    return MilpSolution(status, None, None, None, f"MILP: {h.modelStatusToString(ms)}", stats)
