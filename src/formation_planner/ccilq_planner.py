"""The receding-horizon CCILQ game planner, behind the same interface as the MILP planner.

Entry points
------------
:class:`CcilqPlanner`
    ``plan(t, poses) -> PlanResult``: builds a :class:`~formation_planner.ccilq.CcilqProblem` around
    the previous solution shifted to ``t``, solves it with :func:`~formation_planner.ccilq.solve_ccilq`
    within a hard time budget, verifies the answer on raw geometry with
    :func:`~formation_planner.safety.check_plan` and falls back to the previous plan (trimmed) when
    there is no verified answer in time.

``make_planner(scenario, "ccilq")`` (or ``planner: {kind: ccilq}`` in a scenario) returns one; the
simulator, the benchmark and the planner node use it through the
:class:`~formation_planner.planner.Planner` protocol.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .ccilq import CcilqProblem, CcilqResult, CcilqStatus, CcilqWarmStart, solve_ccilq
from .plan import Plan, PlanResult, PlanStatus
from .receding import Budget, RecedingPlanner, poses_array
from .scenario import Formation, Scenario
from .settings import CcilqSettings, PlannerKind

FloatArray = NDArray[np.float64]


class CcilqPlanner(RecedingPlanner):
    """Receding-horizon CCILQ game planner (seed §2) with shortest-path guidance and a safe fallback.

    Parameters
    ----------
    scenario : Scenario
        World, robots, goals, formation, weights and limits; ``scenario.planner.ccilq`` the settings.
    settings : CcilqSettings, optional
        Overrides ``scenario.planner.ccilq``.

    Notes
    -----
    Per replan:

    1. *Nominal*: the previous solution's inputs shifted to ``t`` (whole steps; the last repeated) and
       replayed from the measured poses, so the nominal is dynamically consistent; at the first call (or
       after a reset or new goals) a turn-and-go rollout along the reference. A robot whose replayed
       plan makes clearly less progress than that rollout (``nominal_switch``), or ends more than
       ``arrival_switch`` from its goal where the rollout gets at least twice as close, takes the
       rollout instead: linearised around a robot at rest (or facing away) the model cannot turn it
       towards its path, so the optimiser would believe it stuck (or able to slide sideways, were the
       heading wrong).
    2. *Guidance*: the reference (C3) and goal targets (C1) come from shortest paths around the
       obstacles inflated by radius + ``safety_margin`` + ``guide_margin`` (the extra room covers the
       chance-constraint back-off, so that waypoints are reachable).
    3. *Clearances*: the chance constraints ask for the body radius (``d_min`` for pairs) plus the safety
       margin, ramped in over ``margin_ramp``; as hard constraints they are never stricter than what the
       current poses satisfy (``min(target, now - recovery_tolerance)``), and the rest of the margin is a
       soft penalty, so a robot that noise pushed a hair into a margin can still move, only not closer.
    4. *Ordering* (deadlock-free by priority): robots are ranked by their progress along the
       formation's direction of travel (the robot ahead first; ranks swap only past
       ``priority_hysteresis``). A separation is owned by the lower-ranked robot of the pair: it carries
       the constraint's Lagrangian terms in its game cost (the other ignores it) and the constraint in
       its trajectory-update QP, against the higher-ranked robot's update (the QPs are solved in rank
       order). The first-ranked robot never yields, so it keeps making progress, and the ranking is a
       strict order: there is no symmetric stand-off (two robots each waiting for the other at the
       entrance of a passage) and nobody has to overtake the robot ahead of it in a queue.
    5. *Solve* within the remaining budget (``cold_time_limit`` for a cold solve, else ``time_limit``).
    6. *Verify*: the solver's nominal is the exact Euler rollout of its inputs (what the robot's
       tracking controller will follow); it is checked on raw geometry (segments against obstacles,
       arena, pairwise closest approach); if it fails, the previous plan is kept (``FALLBACK``: the
       robots go on along a verified plan) or, without one, every robot holds (``INFEASIBLE``). Either
       way the next replan starts from this solution (its warm start), so the solver keeps working on
       it. (Cutting the answer at its first unsafe step and stopping there was tried: robots stopped
       at a passage's corner then could not turn into it.)

    Statuses: ``OPTIMAL`` = converged to tolerance, ``FEASIBLE`` = verified plan, not converged within
    the budget, ``FALLBACK`` = previous plan trimmed, ``INFEASIBLE`` = hold.
    """

    kind = PlannerKind.CCILQ

    def __init__(self, scenario: Scenario, settings: CcilqSettings | None = None) -> None:
        self.settings: CcilqSettings = settings or scenario.planner.ccilq
        s = self.settings
        super().__init__(scenario, s, s.guide_margin)
        self._warm: CcilqWarmStart | None = None
        self._nominal: tuple[float, FloatArray] | None = None  # (t0, inputs (R, N, 2)) of the last solution
        self._rank: FloatArray | None = None
        self.last_result: CcilqResult | None = None
        self.last_problem: CcilqProblem | None = None

    def reset(self) -> None:
        super().reset()
        self._warm = None
        self._nominal = None
        self._rank = None

    @property
    def cold(self) -> bool:
        return self._warm is None or self._nominal is None

    def on_stuck(self, plan: Plan) -> None:
        """The reactive mode leads: the next solve starts from its plan, cold (the game's own last
        solution did not make progress)."""
        self._warm = None
        self._nominal = (plan.t0, plan.inputs.copy())

    def set_goals(self, goals: Mapping[str, Sequence[float]], formation: Formation | None = None) -> None:
        super().set_goals(goals, formation)
        self._warm = None  # new goals: a cold solve
        self._nominal = None
        self._rank = None

    # ------------------------------------------------------------------------------------------
    def _priorities(self, x0: FloatArray, remaining: FloatArray) -> FloatArray:
        """Rank of each robot (0 = first): the one furthest along the formation's direction of travel
        first (ties by file order), re-ranked only past ``priority_hysteresis``.

        The direction is from the centroid of the current positions to that of the goals (once the
        centroids are within ``d_min``, the remaining path lengths take its place).
        Going first the robot ahead means nobody has to overtake; the formation's robots all travel
        the same way in the seed's scenarios.
        """
        scen = self.scenario
        R = len(scen.robots)
        travel = scen.goals.mean(axis=0) - x0[:, :2].mean(axis=0)
        dist = float(np.linalg.norm(travel))
        # progress (larger is further along), or minus the remaining path once the goals are close
        score = x0[:, :2] @ (travel / dist) if dist > scen.d_min else -remaining
        if self._rank is None:
            order = list(np.lexsort((np.arange(R), -score)))
        else:
            order = list(np.argsort(self._rank, kind="stable"))
            h = self.settings.priority_hysteresis
            changed = True
            while changed:
                changed = False
                for a in range(R - 1):
                    i, j = order[a], order[a + 1]
                    if score[j] > score[i] + h:
                        order[a], order[a + 1] = j, i
                        changed = True
        rank = np.empty(R)
        rank[np.asarray(order, dtype=int)] = np.arange(R)
        self._rank = rank
        return rank

    def plan(self, t: float, poses: ArrayLike) -> PlanResult:
        t_start = time.perf_counter()
        s = self.settings
        scen = self.scenario
        x0 = poses_array(scen, poses).copy()
        R, N, dt = len(scen.robots), s.horizon, s.dt
        if self.uncontrolled:
            return self._controlled_plan(t, x0, t_start)
        lim = scen.limits
        radii = scen.radii
        cold = self.cold
        budget = Budget(t_start, s.cold_time_limit if cold else s.time_limit, s.deterministic)
        stats: dict[str, float] = {"cold": 1.0 if cold else 0.0}
        self.begin_replan(t)
        # --- nominal ---------------------------------------------------------------------------
        warm = self._warm
        if not cold and self.last_plan is not None and self.last_plan.ids == scen.ids:
            self.wrap_headings(x0, self.last_plan.sample(t)[:, 2])  # the previous plan's branch
        ref = self.reference(x0[:, :2], dt, N, s.ref_speed_fraction * lim.v_max)
        guide_x, guide_u = self.guided_rollout(x0, ref)
        if not cold and self._nominal is not None:
            t0p, up = self._nominal
            shift = max(0, math.floor((t - t0p) / dt + 1e-6))
            idx = np.minimum(np.arange(N) + shift, up.shape[1] - 1)
            nom_u = up[:, idx].copy()
            nom_x = self.replay(x0, nom_u)
        else:
            shift = 0
            nom_u, nom_x = guide_u, guide_x
        # one batched guidance query: C1 targets along both candidates, remaining lengths of their ends
        # and of the current positions
        pts = np.concatenate([nom_x[:, 1:, :2], guide_x[:, 1:, :2], x0[:, None, :2]], axis=1)
        tg, rem = self.targets_and_remaining(pts)
        targets = tg[:, :N].copy()
        rem_nom, rem_guide, rem_now = rem[:, N - 1], rem[:, 2 * N - 1], rem[:, 2 * N]
        stuck = self.observe_progress(t, x0, rem_now)
        # --- clearances (hard: body + hard_margin, never stricter than the start; soft: the margin
        # profile at each state's time) ---------------------------------------------------------------
        clear = self.clearances(x0, dt * np.arange(1, N + 1))
        if stuck:
            stats["stuck"] = 1.0
            return self.recover(
                t, x0, clear, f"{self.hold_reason}: the reactive mode leads", t_start, stats, stuck=True
            )
        if not cold:
            switched = self.switch_stuck(x0, nom_x, nom_u, guide_x, guide_u, rem_nom, rem_guide)
            targets[switched] = tg[switched, N : 2 * N]
            stats["nominal_switched"] = float(np.sum(switched))
            if warm is not None:
                warm = warm.shifted(shift)
                if warm.qp is not None:
                    warm.qp.warm_shift(shift)
        else:
            stats["nominal_switched"] = float(R)
        ar = scen.arena
        pos_lo = np.minimum(np.stack([ar.x_min + radii, ar.y_min + radii], axis=1), x0[:, :2])
        pos_hi = np.maximum(np.stack([ar.x_max - radii, ar.y_max - radii], axis=1), x0[:, :2])
        # --- priorities ------------------------------------------------------------------------
        rank = self._priorities(x0, rem_now)
        owner = (rank[:, None] > rank[None, :]).astype(float)  # owner[i, j] = 1: i yields to j
        leader, off, fol = self.formation_terms()
        W = np.diag([s.noise_position**2, s.noise_position**2, s.noise_heading**2])
        w = scen.weights
        problem = CcilqProblem(
            dt=dt,
            x0=x0,
            initial_inputs=nom_u,
            goal_targets=targets,
            reference=ref,
            leader=leader,
            offsets=off,
            followers=fol,
            weights=(w.goal, w.smooth, w.ref, w.leader),
            v_min=lim.v_min,
            v_max=lim.v_max,
            omega_max=lim.omega_max,
            pos_lo=pos_lo,
            pos_hi=pos_hi,
            obstacles=self.world_t.polygons,
            obstacle_velocities=self.world_t.velocities if self.world_t.moving else None,
            obstacle_clearance=clear.obstacle_hard,
            obstacle_soft=clear.obstacle_soft,
            pair_distance=clear.pair_hard,
            pair_soft=clear.pair_soft,
            noise=np.repeat(W[None], R, axis=0),
            epsilon=s.epsilon,
            delta=s.delta,
            pair_owner=owner,
            soft_weight=s.soft_weight,
            midpoint=self.midpoint,
        )
        self.last_problem = problem
        spent = time.perf_counter() - t_start
        deadline = budget.at(budget.limit * (1.0 - s.reserve_fraction))
        if deadline - time.perf_counter() < 1e-3:
            why = f"time limit {budget.limit * 1e3:.0f} ms spent on set-up ({spent * 1e3:.1f} ms)"
            return self.recover(t, x0, clear, why, t_start, stats)
        res = solve_ccilq(problem, s, warm_start=warm, deadline=deadline)
        self.last_result = res
        stats.update(
            {
                "iterations": float(res.iterations),
                "outer_iterations": float(res.outer_iterations),
                "max_residual": res.max_residual,
                "converge_s": res.converge_s if res.converge_s is not None else math.inf,
                "solver_s": res.solve_s,
                "setup_ms": spent * 1e3,
                **{k: float(v) for k, v in res.stats.items()},
            }
        )
        if res.status is CcilqStatus.FAILED:
            return self.recover(t, x0, clear, f"solver failed: {res.message}", t_start, stats)
        plan = Plan(scen.ids, float(t), dt, res.states, res.inputs)
        bad = self.verify(plan, clear)
        # The warm start and the nominal of the next replan are this solution, verified or not: the
        # next solve starts again from its neighbourhood.
        self._warm = res.warm_start()
        self._nominal = (float(t), res.inputs)
        if bad:
            return self.recover(t, x0, clear, f"solver answer failed verification: {bad[0]}", t_start, stats)
        status = PlanStatus.OPTIMAL if res.status is CcilqStatus.CONVERGED else PlanStatus.FEASIBLE
        return self.accept_solved(
            status, plan, x0, (guide_x, guide_u), clear, t_start, res.message, None, stats
        )
