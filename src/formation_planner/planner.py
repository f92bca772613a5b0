"""The planner interface every consumer uses (simulator, benchmark, ROS node) and the MILP planner.

Entry points
------------
:class:`Planner`
    Protocol: ``plan(t, poses) -> PlanResult``, ``set_goals(goals, formation)``, ``reset()``.
:func:`make_planner`
    A planner of the kind a scenario (or an explicit ``kind``) asks for.
:class:`MilpPlanner`
    Receding-horizon MILP: each call builds a :class:`~formation_planner.milp.MilpProblem` around the
    previous plan, solves it within ``time_limit``, verifies the answer on raw geometry and falls back
    to the previous plan (trimmed, ending at rest) when there is no verified answer in time.

A replan takes the current poses ``(R, 3)`` in the scenario's robot order, measured at time ``t``,
and returns a plan that starts at ``t``. It never blocks longer than the time limit plus the few
milliseconds needed to package the answer, and the plan it returns is always collision-free on the
planner's geometry.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .dynamics import rollout, rollout_towards, wrap
from .exceptions import ProblemDefinitionError
from .geometry import regular_polygon_normals
from .guide import Router, sample_path
from .milp import MilpProblem, SolveStatus, solve_milp
from .plan import Plan, PlanResult, PlanStatus
from .safety import check_plan
from .scenario import Formation, Scenario
from .settings import MilpSettings, PlannerKind

FloatArray = NDArray[np.float64]


class Planner(Protocol):
    """What the simulator, the benchmark and the planner node need from a planner."""

    kind: PlannerKind
    scenario: Scenario

    def plan(self, t: float, poses: ArrayLike) -> PlanResult:
        """Replan from ``poses`` (R, 3) measured at time ``t`` (s)."""
        ...

    def set_goals(self, goals: Mapping[str, Sequence[float]], formation: Formation | None = None) -> None:
        """New goals (validated; raises ScenarioError and keeps the old ones on a bad goal)."""
        ...

    def reset(self) -> None:
        """Forget the previous plan (e.g. after the robots were moved by hand)."""
        ...

    @property
    def dt(self) -> float:
        """Plan step, s."""
        ...


def make_planner(scenario: Scenario, kind: PlannerKind | str | None = None) -> Planner:
    """The planner ``kind`` (default: the scenario's ``planner.kind``) for ``scenario``."""
    k = PlannerKind(kind) if kind is not None else scenario.planner.kind
    if k is PlannerKind.MILP:
        return MilpPlanner(scenario)
    if k is PlannerKind.CCILQ:
        from .ccilq_planner import CcilqPlanner  # deferred: pulls in OSQP

        return CcilqPlanner(scenario)
    raise ProblemDefinitionError(f"unknown planner kind {kind!r}")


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


class GuidedPlannerBase:
    """Shared parts of the receding-horizon planners: routers, references, goal targets, fallback."""

    kind: PlannerKind

    def __init__(self, scenario: Scenario, margin: float, bevel_angle: float | None = None) -> None:
        self.scenario = scenario
        self.margin = float(margin)
        self.bevel_angle = bevel_angle
        self._routers: dict[float, Router] = {}
        self.last_plan: Plan | None = None

    def router(self, radius: float) -> Router:
        key = round(radius + self.margin + 0.005, 6)
        r = self._routers.get(key)
        if r is None:
            r = Router(self.scenario.obstacles, self.scenario.arena, key, self.bevel_angle)
            self._routers[key] = r
        return r

    def set_goals(self, goals: Mapping[str, Sequence[float]], formation: Formation | None = None) -> None:
        self.scenario = self.scenario.with_goals(goals, formation)

    def reset(self) -> None:
        self.last_plan = None

    def _by_router(self) -> list[tuple[Router, NDArray[np.int64]]]:
        """Robots grouped by their router (one per distinct radius)."""
        groups: dict[float, list[int]] = {}
        for r, rob in enumerate(self.scenario.robots):
            groups.setdefault(rob.radius, []).append(r)
        return [(self.router(rad), np.array(idx, dtype=np.int64)) for rad, idx in groups.items()]

    def reference(self, p0: FloatArray, dt: float, N: int, speed: float) -> FloatArray:
        """Reference positions (R, N, 2) at steps 1..N along each robot's shortest path to its goal."""
        out = np.empty((len(self.scenario.robots), N, 2))
        s = speed * dt * np.arange(1, N + 1)
        goals = self.scenario.goals
        for router, idx in self._by_router():
            for r, path in zip(idx, router.paths(p0[idx], goals[idx]), strict=True):
                out[r] = sample_path(path, np.asarray(s, dtype=np.float64))
        return out

    def targets_and_remaining(self, points: FloatArray) -> tuple[FloatArray, FloatArray]:
        """C1 targets and geodesic distances to the goals for points (R, K, 2) of each robot.

        The target is the goal, or the first waypoint towards it where an obstacle hides it.
        """
        R, K, _ = points.shape
        targets = np.empty_like(points)
        remaining = np.empty((R, K))
        goals = self.scenario.goals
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

    def remaining(self, points: FloatArray) -> FloatArray:
        """Geodesic distance to its goal from one point per robot (R, 2), m."""
        return self.targets_and_remaining(points[:, None, :])[1][:, 0]

    def goal_pair_margins(
        self,
        p0: FloatArray,
        release: float,
        measure: Callable[[FloatArray], FloatArray] | None = None,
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

    def fallback(
        self, t: float, x0: FloatArray, dt: float, N: int, t_start: float, why: str, stats: dict[str, float]
    ) -> PlanResult:
        """The previous plan trimmed to ``t`` (FALLBACK) or, without one, hold in place (INFEASIBLE)."""
        if self.last_plan is not None and self.last_plan.ids == self.scenario.ids:
            plan = self.last_plan.trimmed(t)
            self.last_plan = plan
            return PlanResult(
                PlanStatus.FALLBACK,
                plan,
                time.perf_counter() - t_start,
                f"fallback to the previous plan: {why}",
                None,
                stats,
            )
        plan = Plan.at_rest(self.scenario.ids, t, dt, N, x0)
        return PlanResult(
            PlanStatus.INFEASIBLE,
            plan,
            time.perf_counter() - t_start,
            f"no safe plan, holding: {why}",
            None,
            stats,
        )


class MilpPlanner(GuidedPlannerBase):
    """Receding-horizon MILP formation planner (seed §3), real time.

    Parameters
    ----------
    scenario : Scenario
        World, robots, goals, formation, weights and limits; ``scenario.planner.milp`` the settings.
    settings : MilpSettings, optional
        Overrides ``scenario.planner.milp``.

    Notes
    -----
    Per replan: (1) the nominal trajectory is the previous plan's inputs replayed from the measured
    poses (a turn-and-go rollout along the reference at the first call); (2) the reference and goal
    targets come from shortest paths around the inflated obstacles; (3) position boxes are the trust
    region around the nominal intersected with the reach set and the arena; (4) obstacles are
    inflated by radius + ``safety_margin`` and pairs kept ``d_min + 2 safety_margin`` apart, but never
    more than the current poses already satisfy (so noise that pushes a robot into the margin cannot
    make the problem infeasible: it must only not get worse); (5) :func:`solve_milp` runs within the
    remaining budget, growing the trust region if infeasible; (6) the answer is verified on the raw
    geometry, else the previous plan is kept.
    """

    kind = PlannerKind.MILP

    def __init__(self, scenario: Scenario, settings: MilpSettings | None = None) -> None:
        self.settings = settings or scenario.planner.milp
        super().__init__(scenario, self.settings.safety_margin, self.settings.bevel_angle)
        s = self.settings
        self._sep = regular_polygon_normals(s.separation_faces)
        # Each obstacle's constraint faces: its own plus corner bevels, with the raw support values.
        self._obs_normals = [o.bevel_normals(s.bevel_angle) for o in scenario.obstacles]
        self._obs_support = [o.support(n) for o, n in zip(scenario.obstacles, self._obs_normals, strict=True)]
        self.last_problem: MilpProblem | None = None  # for diagnostics

    @property
    def dt(self) -> float:
        return self.settings.dt

    def plan(self, t: float, poses: ArrayLike) -> PlanResult:
        t_start = time.perf_counter()
        s = self.settings
        scen = self.scenario
        x0 = poses_array(scen, poses).copy()
        R, N, dt = len(scen.robots), s.horizon, s.dt
        lim = scen.limits
        radii = scen.radii
        stats: dict[str, float] = {}
        # --- nominal trajectory --------------------------------------------------------------------
        ref = self.reference(x0[:, :2], dt, N, s.ref_speed_fraction * lim.v_max)
        mid = s.discretisation == "midpoint"
        guide_x, guide_u = rollout_towards(x0, ref, dt, lim.v_max, lim.omega_max, midpoint=mid)
        if self.last_plan is not None and self.last_plan.ids == scen.ids:
            prev_states, prev_inputs = self.last_plan.resampled(t, N)
            x0[:, 2] = prev_states[:, 0, 2] + wrap(x0[:, 2] - prev_states[:, 0, 2])
            guide_x[:, :, 2] += x0[:, 2:3] - guide_x[:, :1, 2]
            nom_u = prev_inputs
            nom_u[:, :, 0] = np.clip(nom_u[:, :, 0], lim.v_min, lim.v_max)
            nom_x = rollout(x0, nom_u, dt, midpoint=mid)
            ends = np.stack([nom_x[:, -1, :2], guide_x[:, -1, :2]], axis=1)  # (R, 2, 2)
            rem = self.targets_and_remaining(ends)[1]
            stuck = stuck_robots(rem[:, 0], rem[:, 1], s.nominal_switch, s.arrival_switch)
            nom_x[stuck] = guide_x[stuck]
            nom_u[stuck] = guide_u[stuck]
            stats_switch = float(np.sum(stuck))
        else:
            nom_x, nom_u = guide_x, guide_u
            stats_switch = float(R)
        targets = self.goal_targets(nom_x[:, 1:, :2])
        # --- clearances per segment --------------------------------------------------------------
        # Hard: the body (radius, d_min), never stricter than what the start already satisfies, so
        # stopping in place is always feasible. Soft (penalised): the safety margin, ramped in over
        # margin_ramp because near-term tracking error is small and a robot between two samples
        # cannot clear a full margin at once.
        obs = scen.obstacles
        n_obs = len(obs)
        F_max = max((len(n) for n in self._obs_normals), default=1)
        grow = np.minimum(1.0, np.arange(N) * dt / max(s.margin_ramp, 1e-9))
        ramp = s.hard_margin + (s.safety_margin - s.hard_margin) * grow  # (N,) margin targets
        offsets = np.full((R, n_obs, N, F_max), np.nan)
        soft = np.zeros((R, n_obs, N))
        clear_slack = np.zeros((R, N))
        for o, (nrm, sup) in enumerate(zip(self._obs_normals, self._obs_support, strict=True)):
            now = (x0[:, :2] @ nrm.T - sup).max(axis=1)  # face distance (R,)
            hard = hard_clearance(now, radii, s.hard_margin, s.recovery_tolerance)
            target = radii[:, None] + ramp[None, :]
            offsets[:, o, :, : len(nrm)] = sup[None, None, :] + target[:, :, None]
            soft[:, o] = target - hard[:, None]
            clear_slack = np.maximum(clear_slack, (radii - hard)[:, None])
        pair = np.zeros((R, R, N))
        pair_soft = np.zeros((R, R, N))
        sep_slack = np.zeros((R, R, N))
        caps = self.goal_pair_margins(
            x0[:, :2], s.goal_margin_release, lambda d: (d @ self._sep.T).max(axis=-1)
        )
        for i in range(R):
            for j in range(i + 1, R):
                now_ij = float((self._sep @ (x0[i, :2] - x0[j, :2])).max())
                margin_ij = float(caps[i, j])
                ramp_ij = np.minimum(ramp, margin_ij)
                hard_ij = float(
                    hard_clearance(
                        np.array([now_ij]),
                        np.array([scen.d_min]),
                        2 * min(s.hard_margin, margin_ij),
                        s.recovery_tolerance,
                    )[0]
                )
                pair[i, j] = pair[j, i] = scen.d_min + 2 * ramp_ij
                pair_soft[i, j] = pair_soft[j, i] = scen.d_min + 2 * ramp_ij - hard_ij
                sep_slack[i, j] = sep_slack[j, i] = max(scen.d_min - hard_ij, 0.0)
        ar = scen.arena
        infl = radii + s.safety_margin
        wall_now = np.minimum(x0[:, :2] - [ar.x_min, ar.y_min], [ar.x_max, ar.y_max] - x0[:, :2]).min(axis=1)
        clear_slack = np.maximum(clear_slack, (radii - wall_now)[:, None])
        a_lo = np.stack([ar.x_min + infl, ar.y_min + infl], axis=1)
        a_hi = np.stack([ar.x_max - infl, ar.y_max - infl], axis=1)
        a_lo = np.minimum(a_lo, x0[:, :2])
        a_hi = np.maximum(a_hi, x0[:, :2])
        reach = lim.v_max * dt * np.arange(N + 1)
        fol = np.array(
            [r.id != scen.formation.leader and r.id in scen.formation.offsets for r in scen.robots]
        )
        off = np.array([scen.formation.offsets.get(r.id, (0.0, 0.0)) for r in scen.robots], dtype=float)
        leader = scen.ids.index(scen.formation.leader)
        w = scen.weights
        why = "no attempt"
        rho = s.trust_region
        band = s.decision_band
        for attempt in range(s.trust_attempts):
            remaining = s.time_limit - (time.perf_counter() - t_start)
            if remaining <= 2e-3:
                why = f"time limit {s.time_limit * 1e3:.0f} ms reached before attempt {attempt + 1}"
                break
            # Position boxes: the trust region around the nominal within the reach set and the arena.
            here = x0[:, None, :2]
            lo = np.maximum(np.maximum(nom_x[:, :, :2] - rho, here - reach[None, :, None]), a_lo[:, None])
            hi = np.minimum(np.minimum(nom_x[:, :, :2] + rho, here + reach[None, :, None]), a_hi[:, None])
            empty = lo > hi
            if np.any(empty):  # nominal outside the arena or reach set: use reach set and arena only
                lo = np.where(empty, np.maximum(here - reach[None, :, None], a_lo[:, None]), lo)
                hi = np.where(empty, np.minimum(here + reach[None, :, None], a_hi[:, None]), hi)
            lo[:, 0] = hi[:, 0] = x0[:, :2]
            problem = MilpProblem(
                dt=dt,
                x0=x0,
                nominal_states=nom_x,
                nominal_inputs=nom_u,
                goal_targets=targets,
                reference=ref,
                leader=leader,
                offsets=off,
                followers=fol,
                weights=(w.goal, w.smooth, w.ref, w.leader),
                v_min=lim.v_min,
                v_max=lim.v_max,
                omega_max=lim.omega_max,
                box_lo=lo,
                box_hi=hi,
                heading_trust=s.heading_trust,
                obstacle_normals=self._obs_normals,
                obstacle_offsets=offsets,
                pair_dmin=pair,
                separation_normals=self._sep,
                obstacle_soft=soft,
                pair_soft=pair_soft,
                norm_faces=s.norm_faces,
                aux_norm_faces=s.aux_norm_faces,
                aux_stride=s.aux_stride,
                midpoint=mid,
                decision_band=band,
            )
            self.last_problem = problem
            sol = solve_milp(
                problem,
                time_limit=remaining,
                improve=s.improve,
                improve_time_limit=s.improve_time_limit,
                improve_deadline=t_start + s.improve_by,
                warm_start=s.warm_start,
                prune=s.prune,
                threads=s.threads,
                scp_iterations=s.scp_iterations,
                scp_tolerance=s.scp_tolerance,
                improve_max_solves=s.improve_max_solves,
                last_resort=True,
            )
            stats = {
                **sol.stats,
                "attempt": float(attempt + 1),
                "trust_region": rho,
                "nominal_switched": stats_switch,
            }
            if sol.states is not None and sol.inputs is not None:
                # Prefer the exact (nonlinear Euler) rollout of the optimised inputs: it is what the
                # robot will do, so a plan kept as a fallback stays dynamically feasible.
                exact = rollout(x0, sol.inputs, dt, midpoint=mid)
                chosen = None
                for states in (exact, sol.states):
                    plan = Plan(scen.ids, float(t), dt, states, sol.inputs)
                    bad = check_plan(
                        plan,
                        radii,
                        obs,
                        ar,
                        scen.d_min,
                        tol=1e-6,
                        clearance_slack=clear_slack,
                        separation_slack=sep_slack,
                    )
                    if not bad:
                        chosen = plan
                        break
                    why = f"solver answer failed verification: {bad[0]}"
                stats["exact_rollout"] = 1.0 if chosen is not None and chosen.states is exact else 0.0
                if chosen is None:
                    break
                self.last_plan = chosen
                status = PlanStatus.OPTIMAL if sol.status is SolveStatus.OPTIMAL else PlanStatus.FEASIBLE
                return PlanResult(
                    status, chosen, time.perf_counter() - t_start, sol.message, sol.objective, stats
                )
            why = sol.message
            if sol.status is not SolveStatus.INFEASIBLE:
                break
            rho *= s.trust_growth
            band *= s.trust_growth
        return self.fallback(t, x0, dt, N, t_start, why, stats)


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
