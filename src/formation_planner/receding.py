"""The receding-horizon core that both planners (MILP and CCILQ) share.

Each planner only assembles and solves its own problem; everything around the solve is here, once:

* guidance (shortest paths, the reference of C3, the goal targets of C1, geodesic remaining lengths);
* the nominal candidates: the previous plan's inputs replayed from the measured poses, a turn-and-go
  rollout along the guidance (for robots the replayed plan leaves stuck), and the reactive plan
  (:mod:`formation_planner.reactive`) when the replayed plan no longer fits the robots or the planner
  is stuck;
* clearances and margins (one margin profile; the hard part never stricter than what the current
  poses satisfy, the verification's slacks from the same numbers);
* the formation terms (leader, followers, offsets);
* verification on raw geometry, and the status of the answer: a verified solver plan is ``OPTIMAL`` or
  ``FEASIBLE``; without one the robots take the reactive plan (``REACTIVE``), else the previous plan
  trimmed (``FALLBACK``), else they hold (``INFEASIBLE``);
* the liveness monitor: no robot getting closer to its goal over ``progress_window`` is a stuck
  verdict, after which the reactive mode leads for ``stuck_hold`` with the priorities rotated;
* budgets: wall-clock limits, or work limits in ``deterministic`` mode.

Entry points
------------
:class:`RecedingPlanner`
    The base class of :class:`~formation_planner.planner.MilpPlanner` and
    :class:`~formation_planner.ccilq_planner.CcilqPlanner`.
:class:`Clearances`
    Hard and soft clearances of one replan, and the verification's slacks.
:class:`Budget`
    A replan's time budget (``inf`` in deterministic mode).
:func:`poses_array`, :func:`stuck_robots`, :func:`hard_clearance`, :func:`argmin_with_lower_bound`,
:func:`plan_duration_hint`
    Pure helpers.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .dynamics import rollout, rollout_towards, wrap
from .exceptions import ProblemDefinitionError
from .geometry import ConvexPolygon, signed_distance
from .guide import Router, sample_path
from .plan import Plan, PlanResult, PlanStatus
from .reactive import ReactiveProblem, ReactiveResult, solve_reactive
from .safety import Violation, check_plan
from .scenario import Formation, Scenario
from .settings import PlannerKind, RecedingSettings
from .world import World, disc_polygon

FloatArray = NDArray[np.float64]
Measure = Callable[[FloatArray], FloatArray]


def poses_array(scenario: Scenario, poses: ArrayLike | Mapping[str, Sequence[float]]) -> FloatArray:
    """Poses as an (R, 3) array in the scenario's robot order (from an array or an id mapping)."""
    if isinstance(poses, Mapping):
        missing = [i for i in scenario.ids if i not in poses]
        if missing:
            raise ProblemDefinitionError(f"poses missing for robots {missing}")
        arr = np.array([list(poses[i])[:3] for i in scenario.ids], dtype=float)
    else:
        arr = np.asarray(poses, dtype=float)
    R = len(scenario.robots)
    if arr.shape != (R, 3):
        raise ProblemDefinitionError(f"poses must have shape ({R}, 3), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ProblemDefinitionError(f"poses contain NaN or infinite values: {arr.tolist()}")
    return arr


def stuck_robots(
    rem_nominal: FloatArray, rem_guide: FloatArray, nominal_switch: float, arrival_switch: float
) -> NDArray[np.bool_]:
    """Which robots take the turn-and-go rollout as their nominal instead of their replayed plan.

    Linearised around a robot at rest (or facing away), the model can move it only along its nominal
    heading, so the optimiser may believe it stuck. A robot switches when its replayed plan ends
    ``nominal_switch`` farther (geodesically) from its goal than the rollout, or, short of its goal,
    ends farther than ``arrival_switch`` from it while the rollout gets at least twice as close.

    Parameters
    ----------
    rem_nominal, rem_guide : ndarray, shape (R,)
        Remaining path length to the goal from the end of the replayed plan and of the rollout, m.
    nominal_switch, arrival_switch : float
        The two thresholds, m.
    """
    rn = np.asarray(rem_nominal, dtype=float)
    rg = np.asarray(rem_guide, dtype=float)
    return np.asarray((rn - rg > nominal_switch) | ((rn > arrival_switch) & (rg < 0.5 * rn)))


def argmin_with_lower_bound(
    bound: FloatArray, cost: Callable[[NDArray[np.int64]], FloatArray], chunk: int = 24
) -> int | None:
    """Index of the smallest finite ``cost`` among ``len(bound)`` candidates, evaluating the costly
    function only where it can matter.

    ``cost(idx)`` gives the costs (n,) of candidates ``idx`` (n,); ``bound`` (M,) is a lower bound of
    each candidate's cost. Candidates are evaluated ``chunk`` at a time in order of their bound, until
    the best cost found is no larger than the next bound. Ties go to the smaller bound. Returns None
    when no candidate has a finite cost.
    """
    b = np.asarray(bound, dtype=float)
    order = np.argsort(b, kind="stable")
    best_k, best_c = -1, math.inf
    for c0 in range(0, len(order), max(int(chunk), 1)):
        if b[order[c0]] > best_c:
            break
        idx = order[c0 : c0 + chunk]
        c = np.asarray(cost(idx), dtype=float)
        m = int(np.argmin(c))
        if c[m] < best_c:
            best_k, best_c = int(idx[m]), float(c[m])
    return best_k if best_k >= 0 and math.isfinite(best_c) else None


def hard_clearance(now: FloatArray, body: FloatArray, hard_margin: float, tol: float) -> FloatArray:
    """The clearance a plan must keep as a hard constraint, given the clearance ``now`` (m).

    ``body`` is the body clearance (the radius, or ``d_min`` for a pair). Normally ``body +
    hard_margin``; never more than ``now - tol`` (so that every face within ``tol`` of the best one
    stays usable and stopping stays feasible); and never below the absolute floor ``body - tol``
    unless the robot is already deeper than that (then ``now - tol``). The floor stops a ratchet in
    which each replan would allow ``tol`` closer than the last.
    """
    now = np.asarray(now, dtype=float)
    body = np.asarray(body, dtype=float)
    relaxed = np.maximum(body - tol, now - tol)
    return np.asarray(np.where(now >= body - tol, np.minimum(body + hard_margin, relaxed), now - tol))


def plan_duration_hint(scenario: Scenario) -> float:
    """A generous time limit for driving the scenario to its goals, s (3x the longest shortest path
    at full speed, plus 20 s)."""
    longest = 0.0
    for rob in scenario.robots:
        r = Router(scenario.obstacles, scenario.arena, rob.radius + 0.02)
        path = r.path(rob.start[:2], rob.goal)
        longest = max(longest, float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))))
    return 3.0 * longest / scenario.limits.v_max + 20.0


def _polyline_distance(q: FloatArray, path: FloatArray) -> float:
    """Distance from point ``q`` (2,) to the polyline ``path`` (M, 2), m."""
    return float(_polyline_distances(np.asarray(q, dtype=float)[None, :], path)[0])


def _polyline_distances(Q: FloatArray, path: FloatArray) -> FloatArray:
    """Distances from points ``Q`` (n, 2) to the polyline ``path`` (M, 2), m (n,)."""
    if len(path) == 1:
        return np.asarray(np.linalg.norm(Q - path[0][None, :], axis=1))
    A, B = path[:-1], path[1:]
    AB = B - A
    L2 = np.maximum(np.sum(AB * AB, axis=1), 1e-18)  # (S,)
    t = np.clip(np.einsum("nsd,sd->ns", Q[:, None, :] - A[None], AB) / L2, 0.0, 1.0)  # (n, S)
    foot = A[None] + t[:, :, None] * AB[None]
    return np.asarray(np.min(np.linalg.norm(foot - Q[:, None, :], axis=2), axis=1))


def _polylines_distance(a: FloatArray, b: FloatArray) -> float:
    """Smallest distance between two polylines (M, 2), (K, 2), m (vertex-to-polyline both ways, exact
    unless two segments cross, which gives 0)."""
    d = float(min(_polyline_distances(a, b).min(), _polyline_distances(b, a).min()))
    if d > 0 and len(a) > 1 and len(b) > 1:
        for p0, p1 in itertools.pairwise(a):
            for q0, q1 in itertools.pairwise(b):
                if _segments_cross(p0, p1, q0, q1):
                    return 0.0
    return d


def _segments_cross(p0: FloatArray, p1: FloatArray, q0: FloatArray, q1: FloatArray) -> bool:
    def orient(a: FloatArray, b: FloatArray, c: FloatArray) -> float:
        return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))

    return (orient(p0, p1, q0) * orient(p0, p1, q1) < 0) and (orient(q0, q1, p0) * orient(q0, q1, p1) < 0)


def _path_prefix(path: FloatArray, length: float) -> FloatArray:
    """The first ``length`` metres of the polyline ``path`` (M, 2)."""
    if len(path) == 1:
        return path
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    if cum[-1] <= length:
        return path
    k = int(np.searchsorted(cum, length))
    f = (length - cum[k - 1]) / max(seg[k - 1], 1e-12)
    end = path[k - 1] + f * (path[k] - path[k - 1])
    return np.asarray(np.vstack([path[:k], end[None]]))


class Budget:
    """The time budget of one replan: ``limit`` seconds of wall clock from ``start`` (a
    ``time.perf_counter()`` value), or no clock at all when ``deterministic`` (work limits bound the
    solvers instead)."""

    def __init__(self, start: float, limit: float, deterministic: bool) -> None:
        self.start = start
        self.limit = limit
        self.deterministic = deterministic

    @property
    def deadline(self) -> float:
        """``perf_counter`` time by which the replan must be done (``inf`` when deterministic)."""
        return math.inf if self.deterministic else self.start + self.limit

    def left(self) -> float:
        """Seconds left (``inf`` when deterministic)."""
        return math.inf if self.deterministic else self.deadline - time.perf_counter()

    def at(self, offset: float) -> float:
        """``perf_counter`` time ``offset`` seconds after the start (``inf`` when deterministic)."""
        return math.inf if self.deterministic else self.start + offset


@dataclass(frozen=True, eq=False)
class Clearances:
    """Clearances of one replan, per constrained sample (N of them).

    All are centre distances (from the raw obstacle, the walls, or the other robot's centre), m,
    measured the way the planner's constraint measures them (``measure``s of
    :meth:`RecedingPlanner.clearances`).

    Attributes
    ----------
    obstacle_hard, obstacle_soft : ndarray, shape (R, P, N)
        Hard bound and soft target of the distance from each obstacle.
    wall_hard : ndarray, shape (R,)
        Hard bound of the distance from the walls.
    pair_hard, pair_soft : ndarray, shape (R, R, N)
        Hard bound and soft target of each pair's separation.
    clear_slack : ndarray, shape (R, N)
        Shortfall of the body clearance (obstacles and walls) the verification allows: the part the
        start already lacks (pose noise can put a robot a hair inside).
    sep_slack : ndarray, shape (R, R, N)
        The same for the separation from ``d_min``.
    """

    obstacle_hard: FloatArray
    obstacle_soft: FloatArray
    wall_hard: FloatArray
    pair_hard: FloatArray
    pair_soft: FloatArray
    clear_slack: FloatArray
    sep_slack: FloatArray


#: Settings a running planner may change (:meth:`RecedingPlanner.set_settings`): its time limits. They
#: are read at every replan; every other setting shapes state built once (margins, routes, problems).
RUNTIME_SETTINGS = frozenset({"time_limit", "improve_time_limit", "cold_time_limit"})


class RecedingPlanner:
    """What the receding-horizon planners share (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
    settings : RecedingSettings
        The planner's settings (a subclass of it).
    guide_margin : float
        Extra inflation of the guidance beyond ``safety_margin``, m.
    bevel_angle : float, optional
        Bevel the guidance's inflated corners (see :meth:`ConvexPolygon.bevel_normals`), rad.
    """

    kind: PlannerKind
    settings: RecedingSettings

    def __init__(
        self,
        scenario: Scenario,
        settings: RecedingSettings,
        guide_margin: float = 0.0,
        bevel_angle: float | None = None,
    ) -> None:
        self.scenario = scenario
        self.settings = settings
        self.margin = float(settings.safety_margin + guide_margin)
        self.bevel_angle = bevel_angle
        self._routers: dict[float, Router] = {}
        self.last_plan: Plan | None = None
        self.last_reactive: ReactiveResult | None = None
        self._anchor: FloatArray | None = None  # each robot's best remaining length at the last progress
        self._progress_t = -math.inf  # time of the last progress, s
        self._stuck_until = -math.inf
        self._rotation = 0
        self.stuck_count = 0
        #: Why the reactive mode leads while :meth:`observe_progress` says stuck.
        self.hold_reason = "no progress"
        # temporary goals of robots that give way: index -> (goal (2,), the robot they make way for,
        # time set, s)
        self.detours: dict[int, tuple[FloatArray, int, float]] = {}
        self._paths_cache: tuple[tuple[bytes, bytes], list[FloatArray]] | None = None
        self.world: World = scenario.world_at(0.0)
        self.world_t: World = self.world  # the world at the current replan's time
        #: Compute the reactive plan when the solver has no verified answer (False in a deadline
        #: worker, whose caller has its own: the answer is then a hold, INFEASIBLE, at once).
        self.recover_locally = True
        # robots that do not follow their plans: id -> (position (2,), velocity (2,)) at set time
        self.uncontrolled: dict[str, tuple[FloatArray, FloatArray]] = {}
        self._sub: tuple[tuple[str, ...], RecedingPlanner] | None = None

    @property
    def dt(self) -> float:
        return self.settings.dt

    def set_settings(self, settings: RecedingSettings) -> None:
        """New settings from the next replan on (run-time tuning): only the fields in
        :data:`RUNTIME_SETTINGS` (the time limits) may differ from the current ones.

        Raises
        ------
        ProblemDefinitionError
            Naming the fields that may not change at run time.
        """
        if type(settings) is not type(self.settings):
            raise ProblemDefinitionError(
                f"settings of type {type(settings).__name__} for a {type(self.settings).__name__} planner"
            )
        fixed = [
            f.name
            for f in dataclasses.fields(settings)
            if f.name not in RUNTIME_SETTINGS and getattr(settings, f.name) != getattr(self.settings, f.name)
        ]
        if fixed:
            raise ProblemDefinitionError(f"planner settings {fixed} cannot change while planning")
        self.settings = settings
        if self._sub is not None:
            self._sub[1].set_settings(settings)

    @property
    def cold(self) -> bool:
        """Whether the next solve starts without a warm start (planners that have one say so)."""
        return False

    @property
    def midpoint(self) -> bool:
        return self.settings.discretisation == "midpoint"

    # -- goals and state -------------------------------------------------------------------------

    @property
    def goals(self) -> FloatArray:
        """The goals the planner steers to now (R, 2): the scenario's, except for robots that give way
        on a temporary detour goal (:meth:`give_way`)."""
        g = self.scenario.goals.copy()
        for r, (q, _, _) in self.detours.items():
            g[r] = q
        return g

    def set_world(self, world: World) -> None:
        """The obstacles from now on (used from the next replan): moved, added, removed, or moving."""
        self.world = world
        self.world_t = world
        self._routers.clear()
        self._paths_cache = None
        self.on_world()

    def on_world(self) -> None:
        """Hook: the obstacles changed (subclasses recompute what they derive from them)."""

    def begin_replan(self, t: float) -> None:
        """Move the world to the replan's time ``t`` (guidance is rebuilt when something moves)."""
        if self.world.moving or self.world_t.t_ref != t:
            moved = self.world.at(t)
            if self.world.moving:
                self._routers.clear()
                self._paths_cache = None
            self.world_t = moved

    def set_goals(self, goals: Mapping[str, Sequence[float]], formation: Formation | None = None) -> None:
        self.scenario = self.scenario.with_goals(goals, formation)
        self._anchor = None
        self._stuck_until = -math.inf
        self.detours.clear()
        self._sub = None

    # -- robots that do not follow their plans ------------------------------------------------------

    def set_uncontrolled(self, bodies: Mapping[str, tuple[ArrayLike, ArrayLike]]) -> None:
        """Robots that left their plans (a frozen driver, a robot pushed by hand): ``{id: (position,
        velocity)}`` (m, m/s, measured now). From the next replan the others keep clear of each as of
        a moving obstacle (its predicted motion, constant velocity) and it is sent a plan that holds
        where it is; an empty mapping ends that."""
        self.uncontrolled = {
            str(k): (np.asarray(p, dtype=float).reshape(2), np.asarray(v, dtype=float).reshape(2))
            for k, (p, v) in bodies.items()
            if k in self.scenario.ids
        }

    def _controlled_plan(self, t: float, x0: FloatArray, t_start: float) -> PlanResult:
        """A replan for the robots under control only (a planner of the same kind over them), with
        each uncontrolled robot a moving disc (keep ``d_min`` between centres); the uncontrolled
        robots hold."""
        scen = self.scenario
        keep = tuple(i for i in scen.ids if i not in self.uncontrolled)
        idx = [scen.ids.index(i) for i in keep]
        if self._sub is None or self._sub[0] != keep:
            robots = tuple(r for r in scen.robots if r.id in keep)
            leader = scen.formation.leader if scen.formation.leader in keep else keep[0]
            lead = scen.robot(leader).goal
            offsets = {r.id: (r.goal[0] - lead[0], r.goal[1] - lead[1]) for r in robots if r.id != leader}
            sub_scen = dataclasses.replace(
                scen, robots=robots, formation=Formation(leader, MappingProxyType(offsets))
            )
            self._sub = (keep, type(self)(sub_scen, self.settings))
        sub = self._sub[1]
        body = scen.d_min - float(np.min(scen.radii[idx]))  # disc radius: centre distance >= d_min
        discs = []
        vels = []
        names = []
        for rid, (pos, vel) in self.uncontrolled.items():
            discs.append(disc_polygon(pos, body))
            vels.append(vel)
            names.append(f"uncontrolled robot {rid}")
        base = self.world.at(t)
        sub.set_world(base.with_obstacles(tuple(discs), np.array(vels).reshape(-1, 2), tuple(names)))
        res = sub.plan(t, x0[idx])
        N = res.plan.horizon
        states = np.repeat(x0[:, None, :], N + 1, axis=1)
        inputs = np.zeros((len(scen.ids), N, 2))
        states[idx] = res.plan.states
        inputs[idx] = res.plan.inputs
        plan = Plan(scen.ids, res.plan.t0, res.plan.dt, states, inputs)
        self.last_plan = plan
        why = f"keeping clear of uncontrolled {sorted(self.uncontrolled)}: {res.message}"
        return PlanResult(
            res.status, plan, time.perf_counter() - t_start, why, res.objective, dict(res.stats)
        )

    def reset(self) -> None:
        self.last_plan = None
        self._anchor = None
        self._stuck_until = -math.inf
        self.detours.clear()

    # -- guidance ----------------------------------------------------------------------------------

    def router(self, radius: float) -> Router:
        key = round(radius + self.margin + 0.005, 6)
        r = self._routers.get(key)
        if r is None:
            r = Router(self.world_t.polygons, self.scenario.arena, key, self.bevel_angle)
            self._routers[key] = r
        return r

    def _by_router(self) -> list[tuple[Router, NDArray[np.int64]]]:
        """Robots grouped by their router (one per distinct radius)."""
        groups: dict[float, list[int]] = {}
        for r, rob in enumerate(self.scenario.robots):
            groups.setdefault(rob.radius, []).append(r)
        return [(self.router(rad), np.array(idx, dtype=np.int64)) for rad, idx in groups.items()]

    def paths(self, p0: FloatArray, goals: FloatArray | None = None) -> list[FloatArray]:
        """Each robot's shortest obstacle-free path from ``p0`` (R, 2) to its goal (default: the goals
        in force, :attr:`goals`)."""
        goals = self.goals if goals is None else goals
        key = (np.asarray(p0, dtype=float).tobytes(), np.asarray(goals, dtype=float).tobytes())
        if self._paths_cache is not None and self._paths_cache[0] == key:
            return list(self._paths_cache[1])
        out: list[FloatArray] = [np.zeros((1, 2))] * len(self.scenario.robots)
        for router, idx in self._by_router():
            for r, path in zip(idx, router.paths(p0[idx], goals[idx]), strict=True):
                out[int(r)] = path
        self._paths_cache = (key, out)  # the same replan asks again (reference, reactive, give-way)
        return list(out)

    def reference(self, p0: FloatArray, dt: float, N: int, speed: float) -> FloatArray:
        """Reference positions (R, N, 2) at steps 1..N along each robot's shortest path to its goal."""
        s = speed * dt * np.arange(1, N + 1)
        return np.stack([sample_path(path, np.asarray(s, dtype=np.float64)) for path in self.paths(p0)])

    def targets_and_remaining(
        self, points: FloatArray, goals: FloatArray | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """C1 targets and geodesic distances to the goals (default: the goals in force) for points
        (R, K, 2) of each robot.

        The target is the goal, or the first waypoint towards it where an obstacle hides it.
        """
        R, K, _ = points.shape
        targets = np.empty_like(points)
        remaining = np.empty((R, K))
        goals = self.goals if goals is None else goals
        for router, idx in self._by_router():
            P = points[idx].reshape(-1, 2)
            G = np.repeat(goals[idx], K, axis=0)
            t, rem = router.waypoints(P, G)
            targets[idx] = t.reshape(len(idx), K, 2)
            remaining[idx] = rem.reshape(len(idx), K)
        return targets, remaining

    def goal_targets(self, nominal_xy: FloatArray) -> FloatArray:
        """C1 targets (R, N, 2) for nominal positions (R, N, 2)."""
        return self.targets_and_remaining(nominal_xy)[0]

    def remaining(self, points: FloatArray, goals: FloatArray | None = None) -> FloatArray:
        """Geodesic distance to its goal (default: the goal in force) from one point per robot (R, 2),
        m."""
        return self.targets_and_remaining(points[:, None, :], goals)[1][:, 0]

    def goal_pair_margins(
        self,
        p0: FloatArray,
        release: float,
        measure: Measure | None = None,
        floor: float = 0.0025,
    ) -> FloatArray:
        """The most separation margin (per robot, beyond ``d_min / 2``) each pair's goals leave, m.

        For pairs of robots both within ``release`` of their goals (positions ``p0`` (R, 2)):
        ``max((measure(g_i - g_j) - d_min) / 2, floor)``, so that a margin never holds two robots
        off goals that are closer than ``d_min`` plus both margins (``d_min`` itself stays a hard
        constraint, and ``floor`` (m) is kept for tracking error: goals closer than
        ``d_min + 2 floor`` are reached to within ``floor``); ``inf`` for the other pairs.
        ``measure`` maps differences (..., 2) to the separation the planner's constraint sees
        (default: the Euclidean norm). Returns (R, R).
        """
        goals = self.scenario.goals
        diff = goals[:, None, :] - goals[None, :, :]
        gap = np.linalg.norm(diff, axis=2) if measure is None else measure(diff)
        out = np.maximum((gap - self.scenario.d_min) / 2, floor)
        near = np.linalg.norm(p0 - goals, axis=1) < release
        return np.asarray(np.where(near[:, None] & near[None, :], out, np.inf))

    # -- the shared pieces of a replan -----------------------------------------------------------

    def formation_terms(self) -> tuple[int, FloatArray, NDArray[np.bool_]]:
        """The leader's index, each robot's offset from it (R, 2) and which robots follow (R,)."""
        scen = self.scenario
        fol = np.array(
            [r.id != scen.formation.leader and r.id in scen.formation.offsets for r in scen.robots]
        )
        off = np.array([scen.formation.offsets.get(r.id, (0.0, 0.0)) for r in scen.robots], dtype=float)
        return scen.ids.index(scen.formation.leader), off, fol

    def margin_profile(self, times: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """The hard and the soft margin (beyond the body) at plan times ``times`` (N,) from the start,
        m: ``hard = hard_margin``; ``soft`` grows from ``hard_margin`` to ``safety_margin`` over
        ``margin_ramp``."""
        s = self.settings
        t = np.asarray(times, dtype=float)
        grow = np.minimum(1.0, t / max(s.margin_ramp, 1e-9))
        soft = s.hard_margin + (s.safety_margin - s.hard_margin) * grow
        return np.full(t.shape, s.hard_margin), np.asarray(soft)

    def clearances(
        self,
        x0: FloatArray,
        times: ArrayLike,
        obstacle_measure: Callable[[FloatArray, int], FloatArray] | None = None,
        pair_measure: Measure | None = None,
    ) -> Clearances:
        """Hard and soft clearances at the constrained samples' ``times`` (N,) for poses ``x0``.

        ``obstacle_measure(points (R, 2), o)`` and ``pair_measure(differences (..., 2))`` give the
        clearance as the planner's constraints see it (default: Euclidean signed distance and norm);
        the hard bounds are never stricter than what the start satisfies (:func:`hard_clearance`).
        """
        s, scen = self.settings, self.scenario
        times = np.asarray(times, dtype=float)
        world = self.world_t
        R, P, N = len(x0), len(world), len(times)
        radii = scen.radii
        tol = s.recovery_tolerance
        _, soft_m = self.margin_profile(times)
        p = x0[:, :2]
        ob_hard = np.zeros((R, P, N))
        ob_soft = np.zeros((R, P, N))
        clear_slack = np.zeros(R)
        grow = s.prediction_margin_rate * np.maximum(times, 0.0)  # (N,): prediction error of a mover
        for o, poly in enumerate(world.polygons):
            now = obstacle_measure(p, o) if obstacle_measure is not None else signed_distance(p, poly)
            hard = hard_clearance(now, radii, s.hard_margin, tol)  # (R,)
            extra = grow if world.moving_mask[o] else np.zeros(N)
            ob_hard[:, o] = hard[:, None] + np.where(hard[:, None] >= radii[:, None], extra[None, :], 0.0)
            ob_soft[:, o] = radii[:, None] + soft_m[None, :] + extra[None, :]
            clear_slack = np.maximum(clear_slack, radii - hard)
        ar = scen.arena
        wall_now = np.minimum(p - [ar.x_min, ar.y_min], [ar.x_max, ar.y_max] - p).min(axis=1)
        wall_hard = hard_clearance(wall_now, radii, 0.0, tol)
        clear_slack = np.maximum(clear_slack, radii - wall_now)
        diff = p[:, None, :] - p[None, :, :]
        pair_now = np.linalg.norm(diff, axis=2) if pair_measure is None else pair_measure(diff)
        caps = self.goal_pair_margins(p, s.goal_margin_release, pair_measure)
        pair_hard = np.zeros((R, R, N))
        pair_soft = np.zeros((R, R, N))
        sep_slack = np.zeros((R, R))
        for i in range(R):
            for j in range(i + 1, R):
                cap = float(caps[i, j])
                h = float(
                    hard_clearance(
                        np.array([pair_now[i, j]]), np.array([scen.d_min]), 2 * min(s.hard_margin, cap), tol
                    )[0]
                )
                pair_hard[i, j] = pair_hard[j, i] = h
                pair_soft[i, j] = pair_soft[j, i] = scen.d_min + 2 * np.minimum(soft_m, cap)
                sep_slack[i, j] = sep_slack[j, i] = max(scen.d_min - h, 0.0)
        return Clearances(
            ob_hard,
            ob_soft,
            np.asarray(wall_hard),
            pair_hard,
            pair_soft,
            np.repeat(np.maximum(clear_slack, 0.0)[:, None], max(N, 1), axis=1)[:, :N]
            if N
            else np.zeros((R, 0)),
            np.repeat(sep_slack[:, :, None], N, axis=2),
        )

    def verify(self, plan: Plan, clear: Clearances) -> list[Violation]:
        """Violations of ``plan`` on raw geometry, with the slacks of ``clear`` (empty: safe)."""
        scen = self.scenario
        N = plan.horizon
        cs = clear.clear_slack[:, :1] * np.ones(N) if clear.clear_slack.shape[1] != N else clear.clear_slack
        ss = clear.sep_slack[:, :, :1] * np.ones(N) if clear.sep_slack.shape[2] != N else clear.sep_slack
        world = self.world_t  # the obstacles of this replan (set_world), moving ones in their frame
        return check_plan(
            plan,
            scen.radii,
            world.polygons,
            scen.arena,
            scen.d_min,
            tol=1e-6,
            clearance_slack=cs,
            separation_slack=ss,
            obstacle_velocities=world.velocities if world.moving else None,
            obstacle_time=world.t_ref,
        )

    # -- nominals ------------------------------------------------------------------------------

    def guided_rollout(self, x0: FloatArray, ref: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The turn-and-go rollout along ``ref`` (R, N, 2): states (R, N+1, 3), inputs (R, N, 2)."""
        lim = self.scenario.limits
        return rollout_towards(x0, ref, self.dt, lim.v_max, lim.omega_max, midpoint=self.midpoint)

    def priorities(self, x0: FloatArray) -> NDArray[np.int64]:
        """The reactive mode's order (first chooser first): the robot with the longest way to go first
        (the others, nearer their goals, give way), rotated by one place at every stuck verdict."""
        rem = self.remaining(x0[:, :2])
        order = np.lexsort((np.arange(len(x0)), -rem))
        return np.asarray(np.roll(order, -self._rotation % max(len(order), 1)), dtype=np.int64)

    def reactive_plan(self, t: float, x0: FloatArray, horizon: int) -> Plan:
        """The reactive mode's plan from ``x0`` at ``t`` over ``horizon`` steps (verified by the
        caller)."""
        scen = self.scenario
        s = self.settings
        R = len(x0)
        tol = s.recovery_tolerance
        radii = scen.radii
        p = x0[:, :2]
        world = self.world_t
        P = len(world)
        sd = np.stack([signed_distance(p, o) for o in world.polygons], axis=1) if P else np.zeros((R, 0))
        oc = hard_clearance(sd, radii[:, None], s.hard_margin, tol) if P else np.zeros((R, 0))
        ar = scen.arena
        wall = np.minimum(p - [ar.x_min, ar.y_min], [ar.x_max, ar.y_max] - p).min(axis=1)
        wc = hard_clearance(wall, radii, s.hard_margin, tol)
        d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=2)
        caps = self.goal_pair_margins(p, s.goal_margin_release)
        pc = hard_clearance(d, np.full_like(d, scen.d_min), 2 * min(s.hard_margin, 1.0), tol)
        pc = np.minimum(pc, np.maximum(scen.d_min + 2 * np.minimum(s.hard_margin, caps), d - tol))
        np.fill_diagonal(pc, 0.0)
        lim = scen.limits
        problem = ReactiveProblem(
            x0=x0,
            dt=self.dt,
            horizon=horizon,
            paths=tuple(self.paths(p)),
            goals=self.goals,
            radii=radii,
            obstacles=world.polygons,
            obstacle_velocities=world.velocities if world.moving else None,
            arena=ar,
            obstacle_clearance=np.asarray(oc),
            wall_clearance=np.asarray(wc),
            pair_distance=np.asarray(pc),
            v_min=lim.v_min,
            v_max=lim.v_max,
            omega_max=lim.omega_max,
            priority=self.priorities(x0),
            midpoint=self.midpoint,
        )
        res = solve_reactive(problem, s.reactive)
        self.last_reactive = res
        return Plan(scen.ids, float(t), self.dt, res.states, res.inputs)

    # -- liveness ------------------------------------------------------------------------------

    def observe_progress(self, t: float, x0: FloatArray, rem_now: FloatArray | None = None) -> bool:
        """Record the robots' remaining lengths to their goals at ``t``; True while the planner counts as
        stuck: no robot got ``progress_min`` closer to its goal than its best so far over
        ``progress_window`` while one is short of its goal (robots that jostle back and forth make no
        progress by this measure). ``rem_now`` (R,), when the caller has it, are the lengths to the
        goals in force (used as they are when no robot is on a detour)."""
        s = self.settings
        rem = (
            rem_now
            if rem_now is not None and not self.detours
            else self.remaining(x0[:, :2], self.scenario.goals)
        )
        self.release_detours(t, x0)
        if self._anchor is None or len(self._anchor) != len(rem):
            self._anchor, self._progress_t = rem.copy(), t
        if np.any(rem < self._anchor - s.progress_min):
            self._anchor = np.minimum(self._anchor, rem)
            self._progress_t = t
        if t < self._stuck_until:
            return True
        if bool(np.any(rem > 0.05)) and t - self._progress_t >= s.progress_window:
            self.hold_reactive(t + s.stuck_hold, "no progress")
            self._rotation += 1
            self.stuck_count += 1
            self._anchor, self._progress_t = rem.copy(), t
            self.give_way(t, x0, rem)
            return True
        return False

    def hold_reactive(self, until: float, reason: str) -> None:
        """Let the reactive mode lead until ``until`` (s; a later hold already set is kept):
        :meth:`observe_progress` says stuck meanwhile, and the replans' messages give ``reason``."""
        if until >= self._stuck_until:
            self._stuck_until = until
            self.hold_reason = reason

    def give_way(self, t: float, x0: FloatArray, rem: FloatArray) -> int | None:
        """A stuck verdict's resolution: the first robot in the priority order that is short of its goal
        and whose path (its next ``give_way_reach`` m) a robot blocks has that robot step off it, to the
        nearest free point at least ``d_min`` plus ``give_way_margin`` from the path (a temporary detour
        goal, released once the path no longer needs the room, see :meth:`release_detours`). Returns the
        robot that gives way, or None."""
        s = self.settings.reactive
        scen = self.scenario
        R = len(x0)
        p = x0[:, :2]
        paths = self.paths(p)
        for i in [int(k) for k in self.priorities(x0)]:
            if rem[i] < 0.05 or i in self.detours:
                continue
            ahead = _path_prefix(paths[i], s.give_way_reach)
            clear_of = scen.d_min + s.give_way_margin
            d = np.array([_polyline_distance(p[j], ahead) if j != i else np.inf for j in range(R)])
            near = np.linalg.norm(p - p[i], axis=1)
            blockers = [j for j in np.argsort(near) if d[j] < clear_of and j not in self.detours]
            for j in blockers:
                q = self._detour_point(int(j), i, p, paths[i], clear_of)
                if q is not None:
                    self.detours[int(j)] = (q, i, t)
                    return int(j)
        return None

    def _detour_point(
        self, j: int, i: int, p: FloatArray, path: FloatArray, clear_of: float
    ) -> FloatArray | None:
        """The free point nearest (geodesically) robot j, at least ``clear_of`` from robot i's ``path``
        and from every other robot, with room for j's body and the planners' margins, that j reaches
        without passing within ``clear_of`` of robot i; None if there is none within
        ``give_way_radius``."""
        s = self.settings.reactive
        scen = self.scenario
        rad = float(scen.radii[j])
        step = 0.05
        n = int(s.give_way_radius / step)
        g = np.arange(-n, n + 1) * step
        Q = p[j] + np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
        Q = Q[np.linalg.norm(Q - p[j], axis=1) <= s.give_way_radius]
        room = rad + self.settings.safety_margin + 0.01
        ar = scen.arena
        ok = (
            (Q[:, 0] >= ar.x_min + room)
            & (Q[:, 0] <= ar.x_max - room)
            & (Q[:, 1] >= ar.y_min + room)
            & (Q[:, 1] <= ar.y_max - room)
        )
        for o in self.world_t.polygons:
            ok &= signed_distance(Q, o) >= room
        ok &= _polyline_distances(Q, path) >= clear_of
        others = np.delete(p, j, axis=0)
        if len(others):
            ok &= np.linalg.norm(Q[:, None, :] - others[None, :, :], axis=2).min(axis=1) >= clear_of
        Q = Q[ok]
        if len(Q) == 0:
            return None
        # geodesic distances with robot i as one more obstacle (an octagon that, inflated like the
        # others, keeps j's centre clear_of from i's): a detour behind i is unreachable
        clearance = rad + self.margin + 0.005
        c, a = np.cos(np.arange(8) * np.pi / 4 + np.pi / 8), np.sin(np.arange(8) * np.pi / 4 + np.pi / 8)
        # (never so large that it contains robot j: a start inside an obstacle sees through it)
        # (its corners, inflated, reach 1 / cos(pi / 8) farther than its faces)
        keep = min(clear_of, (float(np.linalg.norm(p[j] - p[i])) - 0.01) * np.cos(np.pi / 8))
        size = max(keep - clearance, 0.01) / np.cos(np.pi / 8)
        octagon = ConvexPolygon.from_vertices(p[i] + size * np.stack([c, a], axis=1))
        router = Router((*self.world_t.polygons, octagon), scen.arena, clearance, self.bevel_angle)
        # the geodesic of every candidate cost 150-300 ms per stuck verdict (a replan past its limit);
        # the straight-line distance bounds it from below
        k = argmin_with_lower_bound(
            np.linalg.norm(Q - p[j], axis=1), lambda idx: router.geodesic(Q[idx], p[j])
        )
        return np.asarray(Q[k]) if k is not None else None

    def release_detours(self, t: float, x0: FloatArray) -> None:
        """End the detours whose robot's way home no longer crosses the path of the robot it made way
        for (or that robot has arrived, or ``give_way_timeout`` passed)."""
        if not self.detours:
            return
        s = self.settings.reactive
        scen = self.scenario
        p = x0[:, :2]
        real = scen.goals
        for j, (_q, i, t_set) in list(self.detours.items()):
            if t - t_set > s.give_way_timeout or float(np.linalg.norm(p[i] - real[i])) < 0.05:
                del self.detours[j]
                continue
            path_i = self.paths(p, real)[i]
            home = self.router(float(scen.radii[j])).path(p[j], real[j])
            if _polylines_distance(path_i, home) >= scen.d_min + s.give_way_margin:
                del self.detours[j]

    # -- answers -------------------------------------------------------------------------------

    def arrival_guard(
        self, plan: Plan, x0: FloatArray, guide_x: FloatArray, guide_u: FloatArray, clear: Clearances
    ) -> tuple[Plan, int]:
        """The solver's plan, with the turn-and-go rollout spliced in for robots near their goals whose
        planned end stays short of it (a game in a local optimum can circle a goal for seconds), where
        the result still verifies. Returns the plan and how many robots were spliced."""
        s = self.settings
        goals = self.goals
        near = np.linalg.norm(x0[:, :2] - goals, axis=1) < s.arrival_radius
        if not np.any(near):
            return plan, 0
        end_plan = np.linalg.norm(plan.states[:, -1, :2] - goals, axis=1)
        end_guide = np.linalg.norm(guide_x[:, -1, :2] - goals, axis=1)
        bad = near & (end_plan > np.maximum(s.arrival_tolerance, end_guide + s.arrival_slack))
        if not np.any(bad):
            return plan, 0
        states, inputs = plan.states.copy(), plan.inputs.copy()
        states[bad] = guide_x[bad]
        inputs[bad] = guide_u[bad]
        spliced = Plan(plan.ids, plan.t0, plan.dt, states, inputs)
        if self.verify(spliced, clear):
            return plan, 0
        return spliced, int(np.sum(bad))

    def accept_solved(
        self,
        status: PlanStatus,
        plan: Plan,
        x0: FloatArray,
        guide: tuple[FloatArray, FloatArray],
        clear: Clearances,
        t_start: float,
        message: str,
        objective: float | None,
        stats: dict[str, float],
    ) -> PlanResult:
        """Keep a verified solver plan (after the :meth:`arrival_guard`)."""
        plan, n = self.arrival_guard(plan, x0, guide[0], guide[1], clear)
        if n:
            stats["arrival_spliced"] = float(n)
            message = f"{message}; {n} robot(s) near the goal on the turn-and-go rollout"
        return self.accept(status, plan, t_start, message, objective, stats)

    def accept(
        self,
        status: PlanStatus,
        plan: Plan,
        t_start: float,
        message: str,
        objective: float | None,
        stats: dict[str, float],
    ) -> PlanResult:
        """Keep ``plan`` (verified) as the last plan and return it."""
        self.last_plan = plan
        return PlanResult(status, plan, time.perf_counter() - t_start, message, objective, stats)

    def on_stuck(self, plan: Plan) -> None:
        """Hook: the reactive mode leads with ``plan`` because the planner is stuck."""

    def plan(self, t: float, poses: ArrayLike) -> PlanResult:
        """Replan from ``poses`` (R, 3) measured at ``t`` (s); each planner assembles and solves its own
        problem."""
        raise NotImplementedError

    def recover(
        self,
        t: float,
        x0: FloatArray,
        clear: Clearances,
        why: str,
        t_start: float,
        stats: dict[str, float],
        stuck: bool = False,
    ) -> PlanResult:
        """No verified solver plan (or ``stuck``): the reactive plan (REACTIVE), else the previous plan
        trimmed (FALLBACK), else every robot holds (INFEASIBLE)."""
        N = self.settings.horizon
        if not (self.recover_locally or stuck):
            hold = Plan.at_rest(self.scenario.ids, t, self.dt, N, x0)
            return PlanResult(PlanStatus.INFEASIBLE, hold, time.perf_counter() - t_start, why, None, stats)
        plan = self.reactive_plan(t, x0, N)
        bad = self.verify(plan, clear)
        if not bad:
            if stuck:
                self.on_stuck(plan)
            return self.accept(PlanStatus.REACTIVE, plan, t_start, f"reactive mode: {why}", None, stats)
        why = f"{why}; reactive plan failed verification: {bad[0]}"
        if self.world_t.moving:
            return self._recover_moving(t, x0, clear, plan, bad, why, t_start, stats)
        if self.last_plan is not None and self.last_plan.ids == self.scenario.ids:
            trimmed = self.last_plan.trimmed(t)
            return self.accept(
                PlanStatus.FALLBACK, trimmed, t_start, f"fallback to the previous plan: {why}", None, stats
            )
        hold = Plan.at_rest(self.scenario.ids, t, self.dt, N, x0)
        return self.accept(PlanStatus.INFEASIBLE, hold, t_start, f"no safe plan, holding: {why}", None, stats)

    def _recover_moving(
        self,
        t: float,
        x0: FloatArray,
        clear: Clearances,
        reactive: Plan,
        bad: list[Violation],
        why: str,
        t_start: float,
        stats: dict[str, float],
    ) -> PlanResult:
        """:meth:`recover` when obstacles move: one moving onto a robot can leave no plan safe over the
        whole horizon (standing still included), and the previous plan, padded at rest, was only
        checked up to its own end. Of the reactive plan, the previous plan trimmed and a hold, each
        checked against where the obstacles go, keep the one whose first violation comes latest (it
        is replanned at the next tick); ties go to the reactive plan, then to the previous one."""
        N = self.settings.horizon

        def first(v: list[Violation]) -> float:
            return min((x.step for x in v), default=math.inf)

        options: list[tuple[float, int, PlanStatus, Plan, str]] = [
            (
                first(bad),
                2,
                PlanStatus.REACTIVE,
                reactive,
                f"reactive mode (safe for {first(bad):g} steps): {why}",
            )
        ]
        if self.last_plan is not None and self.last_plan.ids == self.scenario.ids:
            trimmed = self.last_plan.trimmed(t)
            f = first(self.verify(trimmed, clear))
            options.append(
                (
                    f,
                    1,
                    PlanStatus.FALLBACK,
                    trimmed,
                    f"fallback to the previous plan (safe for {f:g} steps): {why}",
                )
            )
        hold = Plan.at_rest(self.scenario.ids, t, self.dt, N, x0)
        f = first(self.verify(hold, clear))
        options.append(
            (f, 0, PlanStatus.INFEASIBLE, hold, f"no safe plan, holding (safe for {f:g} steps): {why}")
        )
        _, _, status, plan, msg = max(options, key=lambda o: (o[0], o[1]))
        return self.accept(status, plan, t_start, msg, None, stats)

    def safe_fallback(self, t: float, poses: ArrayLike, why: str, t_start: float | None = None) -> PlanResult:
        """What :meth:`recover` gives from ``poses`` at ``t`` without any solve: the reactive plan, else
        the previous plan trimmed, else a hold (verified on raw geometry)."""
        t0 = time.perf_counter() if t_start is None else t_start
        self.begin_replan(t)
        x0 = poses_array(self.scenario, poses).copy()
        if self.last_plan is not None and self.last_plan.ids == self.scenario.ids:
            self.wrap_headings(x0, self.last_plan.sample(t)[:, 2])
        clear = self.clearances(x0, self.dt * np.arange(self.settings.horizon))
        return self.recover(t, x0, clear, why, t0, {})

    # -- helpers for the nominal of the subclasses ------------------------------------------------

    def switch_stuck(
        self,
        x0: FloatArray,
        nom_x: FloatArray,
        nom_u: FloatArray,
        guide_x: FloatArray,
        guide_u: FloatArray,
        rem_nom: FloatArray,
        rem_guide: FloatArray,
    ) -> NDArray[np.bool_]:
        """Give the robots that their replayed plan leaves stuck the turn-and-go rollout (in place);
        returns which switched."""
        s = self.settings
        stuck = stuck_robots(rem_nom, rem_guide, s.nominal_switch, s.arrival_switch)
        nom_x[stuck] = guide_x[stuck]
        nom_u[stuck] = guide_u[stuck]
        return stuck

    def wrap_headings(self, x0: FloatArray, reference_headings: FloatArray) -> None:
        """Put the measured headings of ``x0`` (in place) on the branch of ``reference_headings``."""
        x0[:, 2] = reference_headings + wrap(x0[:, 2] - reference_headings)

    def replay(self, x0: FloatArray, inputs: FloatArray) -> FloatArray:
        """States (R, N+1, 3) of ``inputs`` (R, N, 2) from ``x0`` with the planner's discretisation."""
        return rollout(x0, inputs, self.dt, midpoint=self.midpoint)
