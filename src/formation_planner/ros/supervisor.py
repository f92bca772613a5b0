"""The planner node's decisions, without ROS (pure): what to plan, when to hold, what to report.

:class:`Supervisor` receives poses and goal messages (from the node's callbacks) and, once per replan
tick, returns a :class:`Tick`: the state, the reason for it, and the action (plan, hold, nothing). The
node runs the solve and publishes; the supervisor never calls the planner itself, so callbacks never
wait for a solve.

States (:class:`formation_msgs_py.status.PlannerState`), in the order they are checked:

``estopped``
    ``/formation/estop`` is true (:meth:`Supervisor.on_estop`): every robot is sent a plan at rest where
    it is measured now (re-made every tick: the robots stop where the e-stop caught them), nothing is
    replanned; a goal sent meanwhile is taken in. On the release planning restarts from the measured
    poses (planner reset).
``waiting_for_poses``
    Some robot has never sent a pose: nothing is planned; the reason lists the robots.
``waiting_for_goal``
    Every robot has a pose but no goal formation was accepted yet: nothing is planned.
``holding``
    A robot's newest pose is older than ``pose_timeout_s`` (by its stamp or by its arrival): it is an
    obstacle at its last known position and every robot is sent a plan at rest, the others where their
    current plan puts them ``hold_lead_s`` ahead (where they are when the hold reaches them), the stale
    one at its last pose. The hold is computed once when it starts and re-sent (re-stamped) every tick
    until every pose is fresh again; planning then restarts from the measured poses (planner reset).
``goal_reached``
    Every robot is within ``goal_tolerance_m`` of its goal: the robots hold there (computed like a
    hold), until a new goal or a robot drifts beyond ``goal_tolerance_m * goal_hysteresis``.
``planning``
    A replan from the newest poses.

Timing: plans use ROS time. A replan's ``t0`` is the newest pose stamp (the capture time, clamped to
now), so the plan's first state is the measured state at its own time; the latency from capture to the
plan reaching a driver (tracker processing, solve, transport: typically 50-150 ms) is absorbed by the
drivers, which sample the plan at their current time and so track where the robot should be now. A
tick with no pose newer than the last replan's does not replan (the last plan still holds).

Robots that do not follow their plans: every tick, :class:`formation_planner.ros.tracking.TrackingMonitor`
compares the measured poses with the plans published (not while the e-stop stands, nor for stale
robots); a robot that has left its plan is listed in the status (``uncontrolled``) and in
:attr:`Tick.uncontrolled` with its estimated velocity, for the planners to keep clear of it.

Obstacles: the scenario file's static obstacles plus the live ones of ``/formation/obstacles``
(:class:`formation_planner.ros.live_world.LiveWorld`, fed by :meth:`Supervisor.on_obstacles`). A tick
after a change carries the new :class:`~formation_planner.world.World` (:attr:`Tick.world`) for the
node to give the planner before it plans; robots whose body overlaps an obstacle (one that arrived on
top of them) are listed in the status (``world.overlapping``) and in the reason: the planners never
let a robot go deeper into an obstacle than it is (their hard clearance is never stricter than the
current one), so it backs out or holds.

Hand-over: :meth:`Supervisor.stop_plan` is the plan a stopping planner sends last (every robot at its
measured pose, already over, so every driver stops at once); :meth:`Supervisor.saved_goal` and
:meth:`Supervisor.restore_goal` keep the goal in force across a restart
(:mod:`formation_planner.ros.goal_state`).
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from formation_msgs_py import names
from formation_msgs_py.diagnostics import DiagnosticReport
from formation_msgs_py.goal import GoalError, goal_id_of
from formation_msgs_py.markers import MarkerSpec, formation_markers
from formation_msgs_py.obstacles import ObstacleError, ObstacleUpdate
from formation_msgs_py.status import PlannerState, PlannerStatus, rolling_figures

from ..plan import Plan, PlanResult, PlanStatus
from ..scenario import Scenario
from ..world import World
from .goal_state import SavedGoal
from .goals import GoalInbox, InboxEntry, ResolvedGoal, check_goal_message, resolve_goal, scenario_goal
from .health import planner_report
from .live_world import LiveWorld
from .settings import PlannerNodeSettings
from .tracking import RobotTracking, TrackingMonitor

FloatArray = NDArray[np.float64]

#: Solve times kept for the rolling figures of the status.
SOLVE_WINDOW = 100
#: A hold point taken from the current plan must lie this close to the measured pose, m (else the
#: measured pose is used: the plan no longer describes the robot).
HOLD_PLAN_TRUST_M = 0.15


@dataclass(frozen=True)
class PoseSample:
    """A measured pose: ``x, y`` (m), ``theta`` (rad), capture ``stamp`` and arrival ``received`` (s);
    ``stamp_ns`` is the exact capture stamp (ns) when known, so a plan can carry it unrounded."""

    x: float
    y: float
    theta: float
    stamp: float
    received: float
    stamp_ns: int = 0


class Action(str, Enum):
    NONE = "none"  # publish nothing new (waiting, or no new pose since the last replan)
    PLAN = "plan"  # run the planner from ``poses`` at ``t0`` and publish its plan
    HOLD = "hold"  # publish ``hold`` (every robot at rest)


@dataclass(frozen=True, eq=False)
class Tick:
    """What the node does on one replan tick."""

    state: PlannerState
    reason: str
    action: Action
    t0: float = 0.0
    t0_ns: int | None = None  # ``t0`` exactly (the newest pose's stamp), for the plan's header
    poses: FloatArray | None = None
    newest_stamp: float = 0.0
    hold: Plan | None = None
    goal_update: ResolvedGoal | None = None  # apply to the planner (set_goals) before anything else
    reset: bool = False  # reset the planner before this replan (after a hold)
    #: Robots not following their plans, with their estimated velocity ``(vx, vy)``, m/s: moving
    #: obstacles for the planners to keep clear of (the planners' safety layer takes them; the node
    #: does not pass them on yet).
    uncontrolled: Mapping[str, tuple[float, float]] = field(default_factory=lambda: MappingProxyType({}))
    #: The obstacles changed: give the planner this world (``set_world``) before anything else.
    world: World | None = None


@dataclass(frozen=True, eq=False)
class GoalContext:
    """What a goal is checked against (taken under the node's lock, used outside it)."""

    scenario: Scenario
    positions: Mapping[str, tuple[float, float]]
    goal_in_force: bool
    generation: int  # goals taken into force so far: a hand-over checks that none came in between


@dataclass(frozen=True, eq=False)
class GoalCheck:
    """A checked goal message: the resolved goal, or the reason it was rejected."""

    entry: InboxEntry
    context: GoalContext
    resolved: ResolvedGoal | None
    reason: str = ""
    goal_id: str | None = None
    unexpected: bool = False  # the rejection comes from an error the checks did not foresee


def check_goal(entry: InboxEntry, ctx: GoalContext) -> GoalCheck:
    """Check a goal message against ``ctx`` (pure, no lock needed; never raises)."""
    if entry.error is not None:
        return GoalCheck(entry, ctx, None, str(entry.error), entry.error.goal_id)
    try:
        resolved = check_goal_message(ctx.scenario, entry.message, ctx.positions, ctx.goal_in_force)
    except GoalError as ex:
        return GoalCheck(entry, ctx, None, str(ex), ex.goal_id, ex.__cause__ is not None)
    return GoalCheck(entry, ctx, resolved, goal_id=resolved.request.goal_id)


class Supervisor:
    """Decision logic of the planner node for ``scenario``'s robots (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
        World and robots; its goals are in force from the start only with ``use_scenario_goals``.
    settings : PlannerNodeSettings
    planner_kind : str
        For the status.
    dt : float
        Step of hold plans, s (the planner's).
    horizon : int
        Steps of hold plans.
    """

    def __init__(
        self, scenario: Scenario, settings: PlannerNodeSettings, planner_kind: str, dt: float, horizon: int
    ) -> None:
        self.scenario = scenario
        self.settings = settings
        self.planner_kind = planner_kind
        self.dt = float(dt)
        self.horizon = int(horizon)
        self.ids = scenario.ids
        self.poses: dict[str, PoseSample] = {}
        self.goal: ResolvedGoal | None = None
        self.goal_info: dict[str, Any] | None = None
        # Goal messages: every one that arrived is either used (taken into force), rejected, or dropped
        # (replaced by a newer one before it was checked: newest wins); goals_received counts those
        # handled so far, so goals_received == goals_used + goals_rejected + goals_dropped.
        self.inbox = GoalInbox()
        self.goals_received = 0
        self.goals_used = 0
        self.goals_rejected = 0
        self.goals_dropped = 0
        self.goal_generation = 0
        self.last_rejection: dict[str, Any] | None = None
        self._pending: ResolvedGoal | None = None
        self.last_plan: Plan | None = None  # the last plan published (replan or hold)
        self._last_replan_plan: Plan | None = None
        self._last_planned_stamp = -math.inf
        self._hold_state: PlannerState | None = None
        self._hold_points: FloatArray | None = None
        self._need_reset = False
        self.reached = False
        self.replans = 0
        self.replan_info: dict[str, Any] | None = None
        self.solve_ms: deque[float] = deque(maxlen=SOLVE_WINDOW)
        self.replan_statuses: deque[PlanStatus] = deque(maxlen=SOLVE_WINDOW)
        self.deadline_misses: deque[bool] = deque(maxlen=SOLVE_WINDOW)
        self.estop = False
        self.estop_since: float | None = None
        self.monitor = TrackingMonitor(self.ids, settings.uncontrolled)
        self.tracking: dict[str, RobotTracking] = {}
        self.state = PlannerState.WAITING_FOR_POSES
        self.reason = "starting"
        self.stale: tuple[str, ...] = ()
        self.waiting_for: tuple[str, ...] = self.ids
        self.world = LiveWorld(scenario)
        self._world_sent = -1  # revision of the world last handed to the planner
        self._last_tick = 0.0
        self.overlapping: dict[str, str] = {}
        if settings.use_scenario_goals:
            resolved = resolve_goal(scenario, scenario_goal(scenario, "scenario"), None, goal_in_force=False)
            self._accept(resolved, "scenario file", 0.0)

    # -- inputs -----------------------------------------------------------------------------------------

    def on_pose(self, robot_id: str, sample: PoseSample) -> bool:
        """Store a pose (ignored for unknown robots, non-finite values or an older stamp). True if kept."""
        if robot_id not in self.ids:
            return False
        if not all(math.isfinite(v) for v in (sample.x, sample.y, sample.theta, sample.stamp)):
            return False
        old = self.poses.get(robot_id)
        if old is not None and sample.stamp < old.stamp:
            return False
        self.poses[robot_id] = sample
        self.monitor.on_pose(robot_id, sample.stamp, sample.x, sample.y)
        return True

    def on_estop(self, engaged: bool, now: float) -> bool:
        """A ``/formation/estop`` message at ``now``; True when it changes the state."""
        if engaged == self.estop:
            return False
        self.estop = engaged
        self.estop_since = now if engaged else None
        self._need_reset = True
        self._hold_state = None
        self._hold_points = None
        self.monitor.reset(now)  # nothing is judged against the plans from before the stop
        return True

    def on_obstacles(
        self, updates: list[ObstacleUpdate], errors: list[ObstacleError], now: float
    ) -> list[str]:
        """A ``/formation/obstacles`` message, converted and checked (its refused markers in
        ``errors``): the obstacles change from the next tick on. Returns one line per change."""
        return self.world.apply(updates, errors, now)

    def positions(self) -> dict[str, tuple[float, float]]:
        return {k: (p.x, p.y) for k, p in self.poses.items()}

    def on_goal_text(
        self,
        text: bytes | str,
        now: float,
        source: str = "topic",
        error: GoalError | None = None,
    ) -> tuple[bool, str]:
        """A ``/formation/goal`` message (or a goal pose as its JSON, ``source`` ``goal_pose``; ``error``:
        one already found invalid), handled at once (put, check, hand over): accept it (it takes force
        at the next tick) or reject it with a reason, keeping the goal in force. Returns ``(accepted,
        reason or summary)``. The planner node does the same in three steps, the check outside its lock
        (:meth:`goal_context`, :func:`check_goal`, :meth:`hand_over`)."""
        self.inbox.put(text, now, source, error)
        entry = self.inbox.take()
        assert entry is not None
        result = None
        while result is None:
            result = self.hand_over(check_goal(entry, self.goal_context()), now)
        return result

    def goal_context(self) -> GoalContext:
        """What the next goal is checked against (call under the node's lock; cheap)."""
        return GoalContext(self.scenario, self.positions(), self.goal is not None, self.goal_generation)

    def hand_over(self, check: GoalCheck, now: float) -> tuple[bool, str] | None:
        """Take a checked goal into force, or record its rejection (call under the node's lock).

        Returns ``(accepted, summary or reason)``, or None when another goal was taken into force since
        the check's context was taken: then check it again against a new :meth:`goal_context`.
        """
        if check.context.generation != self.goal_generation:
            return None
        seq = check.entry.seq
        self.goals_received = max(self.goals_received, seq)
        self.goals_dropped = check.entry.dropped
        if check.resolved is None:
            self.goals_rejected += 1
            self.last_rejection = {"seq": seq, "id": check.goal_id, "reason": check.reason, "at": now}
            return False, check.reason
        self.goals_used += 1
        self._accept(check.resolved, check.entry.source, now, seq)
        return True, f"goal {seq} accepted: {self.goal_info}"

    def _accept(self, resolved: ResolvedGoal, source: str, now: float, seq: int = 0) -> None:
        self.goal_generation += 1
        self.goal = resolved
        self.scenario = resolved.scenario
        self._pending = resolved
        self.reached = False
        self.goal_info = {
            "seq": seq,
            "id": resolved.request.goal_id,
            "kind": resolved.request.kind,
            "source": source,
            "goals": {r.id: [round(r.goal[0], 6), round(r.goal[1], 6)] for r in resolved.scenario.robots},
            "leader": resolved.formation.leader,
            "accepted_at": now,
        }

    # -- the tick --------------------------------------------------------------------------------------

    def _ages(self, now: float) -> dict[str, float]:
        return {k: max(now - p.stamp, now - p.received) for k, p in self.poses.items()}

    def _measured(self) -> FloatArray:
        return np.array([[self.poses[i].x, self.poses[i].y, self.poses[i].theta] for i in self.ids])

    def _hold_from_plan(self, now: float, stale: tuple[str, ...]) -> FloatArray:
        """Hold points (R, 3): the current plan ``hold_lead_s`` ahead, or the measured pose."""
        measured = self._measured()
        pts = measured.copy()
        p = self._last_replan_plan
        if p is not None and p.ids == self.ids and now - p.t0 <= 2 * self.settings.pose_timeout_s + p.dt:
            ahead = p.sample(now + self.settings.hold_lead_s)
            for r, rid in enumerate(self.ids):
                if rid in stale:
                    continue
                if float(np.hypot(*(ahead[r, :2] - measured[r, :2]))) <= HOLD_PLAN_TRUST_M:
                    pts[r] = ahead[r]
        return pts

    def _hold_tick(self, state: PlannerState, reason: str, now: float, stale: tuple[str, ...]) -> Tick:
        if self._hold_state is not state or self._hold_points is None:
            self._hold_points = self._hold_from_plan(now, stale)
            self._hold_state = state
        self._need_reset = True
        hold = Plan.at_rest(self.ids, now, self.dt, self.horizon, self._hold_points)
        return self._set(Tick(state, reason, Action.HOLD, t0=now, hold=hold))

    def _set(self, tick: Tick) -> Tick:
        self.state = tick.state
        self.reason = tick.reason
        return tick

    def goal_errors(self) -> dict[str, float]:
        if self.goal is None:
            return {}
        return {
            r.id: float(math.hypot(self.poses[r.id].x - r.goal[0], self.poses[r.id].y - r.goal[1]))
            for r in self.scenario.robots
            if r.id in self.poses
        }

    def tick(self, now: float) -> Tick:
        """The decision for the replan tick at ``now`` (ROS time, s), with the robots found not to follow
        their plans (:attr:`Tick.uncontrolled`)."""
        self._last_tick = now
        self.world.expire(now)
        t = self._tick(now)
        if t.goal_update is not None or t.reset:  # robots start from rest: judge them after grace_s
            self.monitor.reset(now)
        self.tracking = {} if self.estop else self.monitor.evaluate(now, skip=self.stale)
        unc = {rid: tr.velocity for rid, tr in self.tracking.items() if tr.uncontrolled}
        world = None
        if self.world.revision != self._world_sent:
            world = self.world.world(now)
            self._world_sent = self.world.revision
        if len(self.poses) == len(self.ids):
            self.overlapping = self.world.overlapping(
                self.ids, self._measured()[:, :2], self.scenario.radii, now
            )
        else:
            self.overlapping = {}
        if self.overlapping and t.state in (PlannerState.PLANNING, PlannerState.GOAL_REACHED):
            parts = ", ".join(f"{r} overlaps obstacle {o}" for r, o in sorted(self.overlapping.items()))
            self.reason = t.reason + (
                f"; {parts}: each backs out or holds, never deeper (the planners' hard clearance is "
                "never stricter than the current one)"
            )
            t = dataclasses.replace(t, reason=self.reason)
        return dataclasses.replace(t, uncontrolled=MappingProxyType(unc), world=world)

    def _estop_tick(self, now: float, update: ResolvedGoal | None, missing: tuple[str, ...]) -> Tick:
        since = self.estop_since if self.estop_since is not None else now
        reason = (
            f"emergency stop on {names.ESTOP_TOPIC} for {now - since:.1f} s: every robot holds in place "
            "until a release (formation-estop --release)"
        )
        if missing or self.goal is None:
            extra = f"; no pose yet from {list(missing)}" if missing else "; no goal in force"
            return self._set(Tick(PlannerState.ESTOPPED, reason + extra, Action.NONE, goal_update=update))
        self._need_reset = True
        hold = Plan.at_rest(self.ids, now, self.dt, self.horizon, self._measured())
        return self._set(
            Tick(PlannerState.ESTOPPED, reason, Action.HOLD, t0=now, hold=hold, goal_update=update)
        )

    def _tick(self, now: float) -> Tick:
        s = self.settings
        update, self._pending = self._pending, None
        missing = tuple(i for i in self.ids if i not in self.poses)
        self.waiting_for = missing
        ages = self._ages(now)
        self.stale = tuple(i for i in self.ids if i in ages and ages[i] > s.pose_timeout_s)
        if self.estop:
            return self._estop_tick(now, update, missing)
        if missing:
            topics = ", ".join(f"/{i}/pose" for i in missing)
            return self._set(
                Tick(
                    PlannerState.WAITING_FOR_POSES,
                    f"no pose yet from {list(missing)} (on {topics}): nothing is planned",
                    Action.NONE,
                    goal_update=update,
                )
            )
        if self.goal is None:
            extra = f"; stale poses from {list(self.stale)}" if self.stale else ""
            return self._set(
                Tick(
                    PlannerState.WAITING_FOR_GOAL,
                    f"every robot has a pose; waiting for a goal formation on /formation/goal{extra}",
                    Action.NONE,
                    goal_update=update,
                )
            )
        if self.stale:
            parts = [
                f"{i} ({ages[i]:.2f} s old, last at ({self.poses[i].x:.2f}, {self.poses[i].y:.2f}))"
                for i in self.stale
            ]
            reason = (
                f"stale pose from {', '.join(parts)} (timeout {s.pose_timeout_s:g} s): treated as an "
                "obstacle at its last position; every other robot holds"
            )
            t = self._hold_tick(PlannerState.HOLDING, reason, now, self.stale)
            return Tick(t.state, t.reason, t.action, t.t0, hold=t.hold, goal_update=update)
        errors = self.goal_errors()
        tol = s.goal_tolerance_m * (s.goal_hysteresis if self.reached and update is None else 1.0)
        if update is not None:
            self.reached = False
        if all(e <= tol for e in errors.values()):
            self.reached = True
            t = self._hold_tick(
                PlannerState.GOAL_REACHED,
                f"every robot is within {s.goal_tolerance_m:g} m of its goal (largest error "
                f"{max(errors.values()):.3f} m): holding",
                now,
                (),
            )
            return Tick(t.state, t.reason, t.action, t.t0, hold=t.hold, goal_update=update)
        self.reached = False
        self._hold_state = None
        self._hold_points = None
        newest_pose = max(self.poses.values(), key=lambda p: p.stamp)
        newest = newest_pose.stamp
        if update is None and not self._need_reset and newest <= self._last_planned_stamp:
            return self._set(
                Tick(
                    PlannerState.PLANNING,
                    "no pose newer than the last replan's: the last plan stands",
                    Action.NONE,
                )
            )
        reset, self._need_reset = self._need_reset, False
        far = max(errors, key=lambda k: errors[k])
        return self._set(
            Tick(
                PlannerState.PLANNING,
                f"replanning towards the goal (farthest: {far}, {errors[far]:.2f} m)",
                Action.PLAN,
                t0=min(newest, now),
                t0_ns=newest_pose.stamp_ns if newest <= now and newest_pose.stamp_ns > 0 else None,
                poses=self._measured(),
                newest_stamp=newest,
                goal_update=update,
                reset=reset,
            )
        )

    # -- results --------------------------------------------------------------------------------------

    def _plan_sent(self, plan: Plan, published: float) -> None:
        for r, rid in enumerate(plan.ids):
            self.monitor.on_plan(rid, plan.times, plan.states[r, :, :2], published)

    def on_plan_result(self, result: PlanResult, tick: Tick, published: float | None = None) -> None:
        """Record a replan's result (the node publishes ``result.plan`` at ``published``, s; default:
        the plan's ``t0``)."""
        self.replans += 1
        self.last_plan = result.plan
        self._last_replan_plan = result.plan
        self._last_planned_stamp = tick.newest_stamp
        self._plan_sent(result.plan, result.plan.t0 if published is None else published)
        ms = 1e3 * result.solve_time_s
        self.solve_ms.append(ms)
        self.replan_statuses.append(result.status)
        self.deadline_misses.append(bool(result.stats.get("deadline_miss", 0.0)))
        self.replan_info = {
            "seq": self.replans,
            "t0": result.plan.t0,
            "status": result.status.value,
            "solve_ms": round(ms, 3),
            "message": result.message[:300],
        }

    def on_hold_published(self, tick: Tick, published: float | None = None) -> None:
        if tick.hold is not None:
            self.last_plan = tick.hold
            self._plan_sent(tick.hold, tick.hold.t0 if published is None else published)

    def on_plan_error(self, message: str) -> None:
        """The planner raised: no plan is published (drivers stop on their plan timeout)."""
        self.state = PlannerState.ERROR
        self.reason = f"planner failed: {message}"[:500]
        self._need_reset = True

    # -- outputs --------------------------------------------------------------------------------------

    def status(self, now: float) -> PlannerStatus:
        return PlannerStatus(
            state=self.state,
            reason=self.reason,
            stamp=now,
            planner=self.planner_kind,
            robots=self.ids,
            waiting_for=self.waiting_for,
            stale=self.stale,
            goal=self.goal_info,
            goals_received=self.goals_received,
            goals_used=self.goals_used,
            goals_rejected=self.goals_rejected,
            goals_dropped=self.goals_dropped,
            last_rejection=self.last_rejection,
            replan=self.replan_info,
            solve_ms=rolling_figures(list(self.solve_ms)),
            goal_errors_m=self.goal_errors(),
            estop=self.estop,
            uncontrolled={rid: t.to_dict() for rid, t in self.tracking.items() if t.uncontrolled},
            outcomes=self.outcomes(),
            world=self.world.status(now, self.overlapping),
        )

    def outcomes(self) -> dict[str, int]:
        """Counts of each replan status over the recent window, and of deadline misses."""
        out: dict[str, int] = {}
        for st in self.replan_statuses:
            out[st.value] = out.get(st.value, 0) + 1
        out["deadline_miss"] = sum(self.deadline_misses)
        return out

    def diagnostics(self, name: str, now: float) -> DiagnosticReport:
        """The planner's ``/diagnostics`` report (:func:`formation_planner.ros.health.planner_report`)."""
        fallbacks = sum(
            1 for st in self.replan_statuses if st in (PlanStatus.FALLBACK, PlanStatus.INFEASIBLE)
        )
        return planner_report(
            name,
            self.status(now),
            list(self.solve_ms),
            fallbacks,
            len(self.replan_statuses),
            1.0 / self.settings.replan_rate_hz,
            self.settings.fallback_warn_fraction,
        )

    # -- hand-over ------------------------------------------------------------------------------------

    def stop_plan(self, now: float) -> Plan | None:
        """The last plan of a stopping planner: one sample per robot at its measured pose, due ``now``.

        A driver that receives it is past its end at once (``plan_finished``) and commands zero at its
        next control tick, instead of following the last plan until its plan timeout. None when some
        robot has no pose yet (then nothing was ever planned).
        """
        if any(i not in self.poses for i in self.ids):
            return None
        pts = self._measured()[:, None, :]
        return Plan(self.ids, now, self.dt, pts, np.zeros((len(self.ids), 0, 2)))

    def saved_goal(self, wall_now: float) -> SavedGoal | None:
        """The goal in force as a :class:`SavedGoal` (explicit slots for every robot), or None."""
        if self.goal is None:
            return None
        gid = self.goal_info.get("id") if self.goal_info else None
        req = scenario_goal(self.scenario, None if gid is None else str(gid))
        return SavedGoal(self.scenario.name, self.ids, req.to_json(), wall_now)

    def restore_goal(self, saved: SavedGoal, wall_now: float, now: float, where: str) -> tuple[bool, str]:
        """Resume the goal a previous planner kept (``where``: the file, for messages). Returns
        ``(restored, why)``; a goal that is too old, for another scenario or invalid is not restored,
        and the status says why (``last_rejection``)."""
        age = wall_now - saved.saved_at
        why: str | None = None
        if age > self.settings.restore_goal_max_age_s:
            why = (
                f"kept {age:.0f} s ago, more than restore_goal_max_age_s "
                f"{self.settings.restore_goal_max_age_s:g} s"
            )
        elif saved.scenario != self.scenario.name or tuple(saved.robots) != self.ids:
            why = (
                f"kept for scenario {saved.scenario!r} with robots {list(saved.robots)}, this planner runs "
                f"{self.scenario.name!r} with {list(self.ids)}"
            )
        resolved = None
        if why is None:
            try:  # a file is outside input too: checked like a goal message (only GoalError escapes)
                resolved = check_goal_message(
                    self.scenario, saved.goal_text, self.positions(), goal_in_force=False
                )
            except GoalError as ex:
                why = str(ex)
        if resolved is None:
            msg = f"goal in {where} not restored: {why}"
            self.last_rejection = {"seq": 0, "id": goal_id_of(saved.goal_text), "reason": msg, "at": now}
            return False, msg
        self._accept(resolved, "state file", now)
        assert self.goal_info is not None
        self.goal_info["restored_age_s"] = round(age, 3)
        return True, f"goal restored from {where} (kept {age:.1f} s ago): {self.goal_info}"

    def markers(self, now: float | None = None) -> list[MarkerSpec]:
        """What ``/formation/markers`` shows at ``now`` (s; default: the last tick's time): the arena,
        every obstacle where it is then (static and live), the plans and the goal slots."""
        scen = self.scenario
        t = self._last_tick if now is None else now
        a = scen.arena
        goals: Mapping[str, tuple[float, float]] | None = (
            {r.id: (r.goal[0], r.goal[1]) for r in scen.robots} if self.goal is not None else None
        )
        plans = None
        if self.last_plan is not None:
            plans = {rid: self.last_plan.states[r].tolist() for r, rid in enumerate(self.last_plan.ids)}
        return formation_markers(
            (a.x_min, a.x_max, a.y_min, a.y_max),
            [o.vertices.tolist() for o in self.world.world(t).polygons],
            self.ids,
            scen.radii.tolist(),
            goals,
            plans,
        )
