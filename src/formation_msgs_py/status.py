"""The planner's status on ``/formation/status`` (``std_msgs/String``, JSON; pure: no ROS import).

One JSON object per replan tick (10 Hz by default), schema ``formation_status/1``:

=====================  ==================================================================================
key                    meaning
=====================  ==================================================================================
``schema``             ``"formation_status/1"``
``stamp``              ROS time of the tick, s
``state``              a :class:`PlannerState` value
``reason``             one sentence: why the planner is in that state (what it waits for, who is stale)
``planner``            planner kind (``milp``, ``ccilq``)
``robots``             robot ids in the scenario's order
``waiting_for``        robots that have not sent a pose yet
``stale``              robots whose pose is older than the timeout (held as obstacles)
``goal``               goal in force or null: ``{seq, id, kind, goals: {id: [x, y]}, leader, accepted_at}``
``goals_received``     goal messages handled so far: each one was used, rejected or dropped, so
                       ``goals_received == goals_used + goals_rejected + goals_dropped`` (a message
                       is counted once it has been checked, a millisecond or so after it arrived)
``goals_used``         goal messages taken into force
``goals_rejected``     goal messages rejected (the last one's reason is in ``last_rejection``)
``goals_dropped``      goal messages replaced by a newer one before they were checked (newest wins)
``last_rejection``     last rejected goal or null: ``{seq, id, reason, at}``
``replan``             last replan or null: ``{seq, t0, status, solve_ms, message}``; ``status`` is a
                       ``PlanStatus`` value (``optimal``, ``feasible_within_limit``, ``fallback``,
                       ``infeasible``)
``solve_ms``           rolling figures of the last replans: ``{count, last, median, p95, max}``
``goal_errors_m``      distance of each robot from its goal, m (robots with a pose and a goal)
``estop``              true while ``/formation/estop`` stands (state ``estopped``)
``uncontrolled``       robots whose measured motion has left their plan: ``{id: {v: [vx, vy],
                       position_error_m, velocity_error_mps, since}}`` (estimated velocity, m/s)
``outcomes``           counts over the last replans (the ``solve_ms`` window) of each ``PlanStatus``
                       value, and ``deadline_miss``: replans whose solver answer came too late, so that
                       the reactive mode's plan (``reactive``) went out instead
``world``              the obstacles the planner plans around: ``{obstacles, static, live, overlapping,
                       revision, updates, rejected, last_rejection, last_change}``: ``obstacles`` all of
                       them, ``static`` those of the scenario file, ``live`` those of
                       ``/formation/obstacles`` as ``{ns/id: {velocity, centre, stamp, label}}``
                       (m/s, m at the status's stamp, s), ``overlapping`` ``{robot: obstacle}`` for the
                       robots whose body overlaps one (it backs out or holds), ``revision`` counts the
                       changes, ``last_rejection`` ``{name, reason, at}`` the last marker refused
=====================  ==================================================================================

``goal.source`` says where the goal in force came from: ``topic``, ``scenario file`` or ``state file``
(restored by a restarted planner).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

STATUS_SCHEMA = "formation_status/1"


class PlannerState(str, Enum):
    """What the planner node is doing."""

    WAITING_FOR_POSES = "waiting_for_poses"  # some robot has never sent a pose: nothing is planned
    WAITING_FOR_GOAL = "waiting_for_goal"  # every pose is in, no goal formation yet: nothing is planned
    PLANNING = "planning"  # replanning towards the goal, publishing every robot's plan
    HOLDING = "holding"  # a robot's pose is stale: it is an obstacle, every other robot holds
    GOAL_REACHED = "goal_reached"  # every robot is within the goal tolerance: holding there
    ESTOPPED = "estopped"  # /formation/estop is true: every robot holds in place until a release
    ERROR = "error"  # the planner raised: no plans are published (drivers stop on their timeout)


@dataclass(frozen=True)
class PlannerStatus:
    """A typed view of one status message (see the module docstring for the keys)."""

    state: PlannerState
    reason: str
    stamp: float
    planner: str = ""
    robots: tuple[str, ...] = ()
    waiting_for: tuple[str, ...] = ()
    stale: tuple[str, ...] = ()
    goal: Mapping[str, Any] | None = None
    goals_received: int = 0
    goals_used: int = 0
    goals_rejected: int = 0
    goals_dropped: int = 0
    last_rejection: Mapping[str, Any] | None = None
    replan: Mapping[str, Any] | None = None
    solve_ms: Mapping[str, Any] = field(default_factory=dict)
    goal_errors_m: Mapping[str, float] = field(default_factory=dict)
    estop: bool = False
    uncontrolled: Mapping[str, Any] = field(default_factory=dict)
    outcomes: Mapping[str, int] = field(default_factory=dict)
    world: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema": STATUS_SCHEMA,
            "stamp": round(self.stamp, 6),
            "state": self.state.value,
            "reason": self.reason,
            "planner": self.planner,
            "robots": list(self.robots),
            "waiting_for": list(self.waiting_for),
            "stale": list(self.stale),
            "goal": _plain(self.goal),
            "goals_received": self.goals_received,
            "goals_used": self.goals_used,
            "goals_rejected": self.goals_rejected,
            "goals_dropped": self.goals_dropped,
            "last_rejection": _plain(self.last_rejection),
            "replan": _plain(self.replan),
            "solve_ms": _plain(self.solve_ms),
            "goal_errors_m": {k: round(float(v), 4) for k, v in self.goal_errors_m.items()},
            "estop": self.estop,
            "uncontrolled": _plain(self.uncontrolled),
            "outcomes": dict(self.outcomes),
            "world": _plain(self.world),
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), allow_nan=False)

    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> PlannerStatus:
        """Read a status mapping back; raises ValueError for another schema or an unknown state."""
        if d.get("schema") != STATUS_SCHEMA:
            raise ValueError(f"not a {STATUS_SCHEMA} message: schema {d.get('schema')!r}")
        return PlannerStatus(
            state=PlannerState(d["state"]),
            reason=str(d.get("reason", "")),
            stamp=float(d.get("stamp", 0.0)),
            planner=str(d.get("planner", "")),
            robots=tuple(d.get("robots", ())),
            waiting_for=tuple(d.get("waiting_for", ())),
            stale=tuple(d.get("stale", ())),
            goal=d.get("goal"),
            goals_received=int(d.get("goals_received", 0)),
            goals_used=int(d.get("goals_used", 0)),
            goals_rejected=int(d.get("goals_rejected", 0)),
            goals_dropped=int(d.get("goals_dropped", 0)),
            last_rejection=d.get("last_rejection"),
            replan=d.get("replan"),
            solve_ms=d.get("solve_ms") or {},
            goal_errors_m=d.get("goal_errors_m") or {},
            estop=bool(d.get("estop", False)),
            uncontrolled=d.get("uncontrolled") or {},
            outcomes={str(k): int(v) for k, v in (d.get("outcomes") or {}).items()},
            world=d.get("world") or {},
        )

    @staticmethod
    def from_json(text: str) -> PlannerStatus:
        return PlannerStatus.from_dict(json.loads(text))


def _plain(v: Any) -> Any:
    if isinstance(v, Mapping):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, float):
        return round(v, 6)
    return v


def rolling_figures(values: Sequence[float]) -> dict[str, Any]:
    """``{count, last, median, p95, max}`` of solve times (ms), None entries when there are none."""
    if not values:
        return {"count": 0, "last": None, "median": None, "p95": None, "max": None}
    s = sorted(values)
    n = len(s)
    median = s[n // 2] if n % 2 else 0.5 * (s[n // 2 - 1] + s[n // 2])
    p95 = s[min(n - 1, max(0, round(0.95 * (n - 1))))]
    return {
        "count": n,
        "last": round(values[-1], 3),
        "median": round(median, 3),
        "p95": round(p95, 3),
        "max": round(s[-1], 3),
    }
