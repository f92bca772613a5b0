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
from collections.abc import Mapping, Sequence
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .exceptions import ProblemDefinitionError
from .geometry import regular_polygon_normals
from .milp import MilpProblem, SolveStatus, solve_milp
from .plan import Plan, PlanResult, PlanStatus
from .receding import Budget, RecedingPlanner, plan_duration_hint, poses_array, stuck_robots
from .scenario import Formation, Scenario
from .settings import MilpSettings, PlannerKind
from .world import World

__all__ = ["MilpPlanner", "Planner", "make_planner", "plan_duration_hint", "poses_array", "stuck_robots"]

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

    def set_world(self, world: World) -> None:
        """The obstacles from the next replan on (moved, added, removed, or moving)."""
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


class MilpPlanner(RecedingPlanner):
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
        self.settings: MilpSettings = settings or scenario.planner.milp
        super().__init__(scenario, self.settings, 0.0, self.settings.bevel_angle)
        s = self.settings
        self._sep = regular_polygon_normals(s.separation_faces)
        self.last_problem: MilpProblem | None = None  # for diagnostics
        self.on_world()

    def on_world(self) -> None:
        # Each obstacle's constraint faces: its own plus corner bevels, with the support values where
        # the obstacles are at the current replan's time.
        self._obs_normals = [o.bevel_normals(self.settings.bevel_angle) for o in self.world.polygons]
        self._support_at(self.world_t)

    def _support_at(self, world: World) -> None:
        self._obs_support = [o.support(n) for o, n in zip(world.polygons, self._obs_normals, strict=True)]

    def _face_distance(self, points: FloatArray, o: int) -> FloatArray:
        """The MILP's measure of clearance from obstacle ``o``: the largest face distance over its own
        and its bevel faces (a lower bound of the Euclidean distance)."""
        return np.asarray((points @ self._obs_normals[o].T - self._obs_support[o]).max(axis=1))

    def _pair_measure(self, diff: FloatArray) -> FloatArray:
        """The MILP's measure of separation: the support of the octagon around ``d_min``."""
        return np.asarray((diff @ self._sep.T).max(axis=-1))

    def plan(self, t: float, poses: ArrayLike) -> PlanResult:
        t_start = time.perf_counter()
        s = self.settings
        scen = self.scenario
        x0 = poses_array(scen, poses).copy()
        R, N, dt = len(scen.robots), s.horizon, s.dt
        if self.uncontrolled:
            return self._controlled_plan(t, x0, t_start)
        lim = scen.limits
        budget = Budget(t_start, s.time_limit, s.deterministic)
        stats: dict[str, float] = {}
        self.begin_replan(t)
        if self.world.moving:
            self._support_at(self.world_t)
        # --- nominal trajectory --------------------------------------------------------------------
        ref = self.reference(x0[:, :2], dt, N, s.ref_speed_fraction * lim.v_max)
        guide_x, guide_u = self.guided_rollout(x0, ref)
        n_switch = R
        fail_fast = False  # robots switched to their rollouts: no branch-and-cut last resort
        if self.last_plan is not None and self.last_plan.ids == scen.ids:
            prev_states, prev_inputs = self.last_plan.resampled(t, N)
            self.wrap_headings(x0, prev_states[:, 0, 2])
            guide_x[:, :, 2] += x0[:, 2:3] - guide_x[:, :1, 2]
            nom_u = prev_inputs
            nom_u[:, :, 0] = np.clip(nom_u[:, :, 0], lim.v_min, lim.v_max)
            nom_x = self.replay(x0, nom_u)
            ends = np.stack([nom_x[:, -1, :2], guide_x[:, -1, :2], x0[:, :2]], axis=1)  # (R, 3, 2)
            rem = self.targets_and_remaining(ends)[1]
            switched = self.switch_stuck(x0, nom_x, nom_u, guide_x, guide_u, rem[:, 0], rem[:, 1])
            n_switch = int(np.sum(switched))
            fail_fast = n_switch > 0
            stuck = self.observe_progress(t, x0, rem[:, 2])
        else:
            nom_x, nom_u = guide_x, guide_u
            stuck = self.observe_progress(t, x0)
        # --- clearances per segment (hard: the body and hard_margin, never stricter than the start;
        # soft: the margin profile at each segment's start time) -------------------------------------
        clear = self.clearances(x0, dt * np.arange(N), self._face_distance, self._pair_measure)
        # The reactive plan leads while the planner is stuck. (After a replan without a verified answer
        # the nominal is the reactive plan that replaced it, replayed: every disjunction of the warm
        # start is then satisfiable.)
        if stuck:
            stats["stuck"] = 1.0
            return self.recover(
                t, x0, clear, f"{self.hold_reason}: the reactive mode leads", t_start, stats, stuck=True
            )
        targets = self.goal_targets(nom_x[:, 1:, :2])
        world = self.world_t
        n_obs = len(world)
        F_max = max((len(n) for n in self._obs_normals), default=1)
        offsets = np.full((R, n_obs, N, F_max), np.nan)
        for o, sup in enumerate(self._obs_support):
            # a moving obstacle: each face's support over the segment's time (the larger end: the
            # polygon swept over the segment stays behind it)
            drift = self._obs_normals[o] @ world.velocities[o]  # (F,) m/s along each face normal
            swept = np.maximum(np.outer(dt * np.arange(N), drift), np.outer(dt * np.arange(1, N + 1), drift))
            offsets[:, o, :, : len(sup)] = (
                sup[None, None, :] + swept[None] + clear.obstacle_soft[:, o, :, None]
            )
        soft = clear.obstacle_soft - clear.obstacle_hard
        ar = scen.arena
        infl = scen.radii + s.safety_margin
        a_lo = np.minimum(np.stack([ar.x_min + infl, ar.y_min + infl], axis=1), x0[:, :2])
        a_hi = np.maximum(np.stack([ar.x_max - infl, ar.y_max - infl], axis=1), x0[:, :2])
        reach = lim.v_max * dt * np.arange(N + 1)
        leader, off, fol = self.formation_terms()
        w = scen.weights
        why = "no attempt"
        rho = s.trust_region
        band = s.decision_band
        for attempt in range(s.trust_attempts):
            remaining = budget.left()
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
                pair_dmin=clear.pair_soft,
                separation_normals=self._sep,
                obstacle_soft=soft,
                pair_soft=clear.pair_soft - clear.pair_hard,
                norm_faces=s.norm_faces,
                aux_norm_faces=s.aux_norm_faces,
                aux_stride=s.aux_stride,
                midpoint=self.midpoint,
                decision_band=band,
            )
            self.last_problem = problem
            sol = solve_milp(
                problem,
                time_limit=remaining,
                improve=s.improve,
                improve_time_limit=s.improve_time_limit,
                improve_deadline=budget.at(s.improve_by),
                warm_start=s.warm_start,
                prune=s.prune,
                threads=s.threads,
                scp_iterations=s.scp_iterations,
                scp_tolerance=s.scp_tolerance,
                improve_max_solves=s.improve_max_solves,
                # with switched nominals an unrepairable warm start means the rollouts conflict, and
                # branch-and-cut did not find a point in the time left in any replan measured: the
                # reactive mode answers at once instead of after the time limit
                last_resort=not fail_fast,
                deterministic=s.deterministic,
            )
            stats = {
                **stats,
                **sol.stats,
                "attempt": float(attempt + 1),
                "trust_region": rho,
                "nominal_switched": float(n_switch),
            }
            if sol.states is not None and sol.inputs is not None:
                # Prefer the exact rollout of the optimised inputs: it is what the robot will do, so a
                # plan kept as a fallback stays dynamically feasible.
                exact = self.replay(x0, sol.inputs)
                chosen = None
                for states in (exact, sol.states):
                    plan = Plan(scen.ids, float(t), dt, states, sol.inputs)
                    bad = self.verify(plan, clear)
                    if not bad:
                        chosen = plan
                        break
                    why = f"solver answer failed verification: {bad[0]}"
                stats["exact_rollout"] = 1.0 if chosen is not None and chosen.states is exact else 0.0
                if chosen is None:
                    break
                status = PlanStatus.OPTIMAL if sol.status is SolveStatus.OPTIMAL else PlanStatus.FEASIBLE
                return self.accept_solved(
                    status, chosen, x0, (guide_x, guide_u), clear, t_start, sol.message, sol.objective, stats
                )
            why = sol.message
            if fail_fast and sol.status is SolveStatus.INFEASIBLE:
                # Robots switched to their rollouts and the warm start is not repairable: the rollouts
                # run into each other (two robots meeting at a passage, measured on the 4 x 3
                # benchmark: 60 such replans in a row, each to the time limit). The reactive mode,
                # which resolves such meetings by priority, leads for ``blocked_hold`` instead.
                self.hold_reactive(t + s.blocked_hold, "rollouts blocked")
                stats["blocked"] = 1.0
                why = f"{why} (with {n_switch} robot(s) on their rollouts)"
                break
            if sol.status is not SolveStatus.INFEASIBLE:
                break
            rho *= s.trust_growth
            band *= s.trust_growth
        return self.recover(t, x0, clear, why, t_start, stats)
