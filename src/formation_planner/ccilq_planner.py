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
from .dynamics import rollout, rollout_towards, wrap
from .geometry import signed_distance
from .plan import Plan, PlanResult, PlanStatus
from .planner import GuidedPlannerBase, poses_array, stuck_robots
from .safety import check_plan
from .scenario import Formation, Scenario
from .settings import CcilqSettings, PlannerKind

FloatArray = NDArray[np.float64]


class CcilqPlanner(GuidedPlannerBase):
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
        self.settings = settings or scenario.planner.ccilq
        s = self.settings
        super().__init__(scenario, s.safety_margin + s.guide_margin)
        self._warm: CcilqWarmStart | None = None
        self._nominal: tuple[float, FloatArray] | None = None  # (t0, inputs (R, N, 2)) of the last solution
        self._rank: FloatArray | None = None
        self.last_result: CcilqResult | None = None
        self.last_problem: CcilqProblem | None = None

    @property
    def dt(self) -> float:
        return self.settings.dt

    def reset(self) -> None:
        super().reset()
        self._warm = None
        self._nominal = None
        self._rank = None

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
        lim = scen.limits
        radii = scen.radii
        mid = s.discretisation == "midpoint"
        cold = self._warm is None or self._nominal is None
        budget = s.cold_time_limit if cold else s.time_limit
        stats: dict[str, float] = {"cold": 1.0 if cold else 0.0}
        # --- nominal ---------------------------------------------------------------------------
        warm = self._warm
        if not cold and self.last_plan is not None and self.last_plan.ids == scen.ids:
            th_prev = self.last_plan.sample(t)[:, 2]
            x0[:, 2] = th_prev + wrap(x0[:, 2] - th_prev)  # the heading on the previous plan's branch
        ref = self.reference(x0[:, :2], dt, N, s.ref_speed_fraction * lim.v_max)
        guide_x, guide_u = rollout_towards(x0, ref, dt, lim.v_max, lim.omega_max, midpoint=mid)
        if not cold and self._nominal is not None:
            t0p, up = self._nominal
            shift = max(0, math.floor((t - t0p) / dt + 1e-6))
            idx = np.minimum(np.arange(N) + shift, up.shape[1] - 1)
            nom_u = up[:, idx].copy()
            nom_x = rollout(x0, nom_u, dt, midpoint=mid)
        else:
            shift = 0
            nom_u, nom_x = guide_u, guide_x
        # one batched guidance query: C1 targets along both candidates, remaining lengths of their ends
        # and of the current positions
        pts = np.concatenate([nom_x[:, 1:, :2], guide_x[:, 1:, :2], x0[:, None, :2]], axis=1)
        tg, rem = self.targets_and_remaining(pts)
        targets = tg[:, :N].copy()
        rem_nom, rem_guide, rem_now = rem[:, N - 1], rem[:, 2 * N - 1], rem[:, 2 * N]
        if not cold:
            stuck = stuck_robots(rem_nom, rem_guide, s.nominal_switch, s.arrival_switch)
            nom_u[stuck] = guide_u[stuck]
            nom_x[stuck] = guide_x[stuck]
            targets[stuck] = tg[stuck, N : 2 * N]
            stats["nominal_switched"] = float(np.sum(stuck))
            if warm is not None:
                warm = warm.shifted(shift)
                if warm.qp is not None:
                    warm.qp.warm_shift(shift)
        else:
            stats["nominal_switched"] = float(R)
        # --- clearances ------------------------------------------------------------------------
        obs = scen.obstacles
        n_obs = len(obs)
        ramp = s.safety_margin * np.minimum(1.0, np.arange(1, N + 1) * dt / max(s.margin_ramp, 1e-9))  # (N,)
        tol = s.recovery_tolerance
        c_full = radii[:, None, None] + ramp[None, None, :]  # (R, 1, N)
        sd_now = np.stack([signed_distance(x0[:, :2], o) for o in obs], axis=1) if n_obs else np.zeros((R, 0))
        obs_hard = np.minimum(np.broadcast_to(c_full, (R, n_obs, N)), sd_now[:, :, None] - tol)
        obs_soft = np.broadcast_to(c_full, (R, n_obs, N)).copy()
        d_now = np.linalg.norm(x0[:, None, :2] - x0[None, :, :2], axis=2)
        caps = self.goal_pair_margins(x0[:, :2], s.goal_margin_release)  # (R, R)
        p_full = scen.d_min + 2 * np.minimum(ramp[None, None, :], caps[:, :, None])  # (R, R, N)
        # never stricter than the current distance (less tol), but never below d_min - tol unless
        # already deeper: without that floor each replan could allow tol closer than the last
        floor = np.where(d_now >= scen.d_min - tol, np.maximum(scen.d_min - tol, d_now - tol), d_now - tol)
        pair_hard = np.minimum(p_full, floor[:, :, None])
        pair_soft = p_full.copy()
        # body-level slack of the verification (the part of the body clearance the start already lacks)
        clear_slack = np.zeros((R, N))
        if n_obs:
            clear_slack = np.maximum(
                clear_slack, (radii - np.minimum(radii, sd_now.min(axis=1) - tol))[:, None]
            )
        ar = scen.arena
        wall_now = np.minimum(x0[:, :2] - [ar.x_min, ar.y_min], [ar.x_max, ar.y_max] - x0[:, :2]).min(axis=1)
        clear_slack = np.maximum(clear_slack, (radii - wall_now)[:, None])
        sep_slack = np.maximum(0.0, scen.d_min - (d_now - tol))[:, :, None] * np.ones(N)
        np.einsum("iik->ik", sep_slack)[:] = 0.0
        pos_lo = np.minimum(np.stack([ar.x_min + radii, ar.y_min + radii], axis=1), x0[:, :2])
        pos_hi = np.maximum(np.stack([ar.x_max - radii, ar.y_max - radii], axis=1), x0[:, :2])
        # --- priorities ------------------------------------------------------------------------
        rank = self._priorities(x0, rem_now)
        owner = (rank[:, None] > rank[None, :]).astype(float)  # owner[i, j] = 1: i yields to j
        fol = np.array(
            [r.id != scen.formation.leader and r.id in scen.formation.offsets for r in scen.robots]
        )
        off = np.array([scen.formation.offsets.get(r.id, (0.0, 0.0)) for r in scen.robots], dtype=float)
        W = np.diag([s.noise_position**2, s.noise_position**2, s.noise_heading**2])
        w = scen.weights
        problem = CcilqProblem(
            dt=dt,
            x0=x0,
            initial_inputs=nom_u,
            goal_targets=targets,
            reference=ref,
            leader=scen.ids.index(scen.formation.leader),
            offsets=off,
            followers=fol,
            weights=(w.goal, w.smooth, w.ref, w.leader),
            v_min=lim.v_min,
            v_max=lim.v_max,
            omega_max=lim.omega_max,
            pos_lo=pos_lo,
            pos_hi=pos_hi,
            obstacles=tuple(obs),
            obstacle_clearance=obs_hard,
            obstacle_soft=obs_soft,
            pair_distance=pair_hard,
            pair_soft=pair_soft,
            noise=np.repeat(W[None], R, axis=0),
            epsilon=s.epsilon,
            delta=s.delta,
            pair_owner=owner,
            soft_weight=s.soft_weight,
            midpoint=mid,
        )
        self.last_problem = problem
        spent = time.perf_counter() - t_start
        deadline = t_start + budget * (1.0 - s.reserve_fraction)
        if deadline - time.perf_counter() < 1e-3:
            return self.fallback(
                t,
                x0,
                dt,
                N,
                t_start,
                f"time limit {budget * 1e3:.0f} ms spent on set-up ({spent * 1e3:.1f} ms)",
                stats,
            )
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
            return self.fallback(t, x0, dt, N, t_start, f"solver failed: {res.message}", stats)
        plan = Plan(scen.ids, float(t), dt, res.states, res.inputs)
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
        # The warm start and the nominal of the next replan are this solution, verified or not: the
        # next solve starts again from its neighbourhood.
        self._warm = res.warm_start()
        self._nominal = (float(t), res.inputs)
        if bad:
            return self.fallback(t, x0, dt, N, t_start, f"solver answer failed verification: {bad[0]}", stats)
        self.last_plan = plan
        status = PlanStatus.OPTIMAL if res.status is CcilqStatus.CONVERGED else PlanStatus.FEASIBLE
        return PlanResult(status, plan, time.perf_counter() - t_start, res.message, None, stats)
