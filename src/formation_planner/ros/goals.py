"""Goal requests (:class:`formation_msgs_py.goal.GoalRequest`) resolved against a scenario (pure).

:func:`resolve_goal` turns a request into per-robot goals and a leader-follower formation, and checks
them the way a scenario file's goals are checked (:meth:`Scenario.with_goals`): every robot known,
every goal finite, inside the arena and clear of the obstacles inflated by the robot's radius, goals
at least ``d_min`` apart. A shape's slots go to the robots by the assignment that minimises the total
squared travel from their current positions (:func:`formation_planner.shapes.assign_slots`).

:func:`goal_from_text` parses and resolves in one step; both raise :class:`GoalError` with the reason,
which the planner node puts on ``/formation/status`` while the previous goal stays in force.
:func:`check_goal_message` does the same for a message as it arrives (serialised bytes or text) and
raises nothing but :class:`GoalError`, whatever the input.

:class:`GoalInbox` hands goal messages from the subscription callback (which only stores them) to the
thread that checks them: newest wins, and a goal that a newer one replaced before it was checked is
counted as dropped.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from formation_msgs_py.goal import GoalError, GoalRequest, goal_text_from_cdr, parse_goal

from ..exceptions import FormationError
from ..guide import path_lengths
from ..scenario import Formation, Scenario
from ..shapes import assign_slots, formation_slots


@dataclass(frozen=True, eq=False)
class ResolvedGoal:
    """A validated goal: the request, each robot's goal (x, y), the formation, the scenario with them."""

    request: GoalRequest
    goals: Mapping[str, tuple[float, float]]
    formation: Formation
    scenario: Scenario


def resolve_goal(
    scen: Scenario,
    req: GoalRequest,
    positions: Mapping[str, Sequence[float]] | None = None,
    goal_in_force: bool = True,
) -> ResolvedGoal:
    """Goals and formation of ``req`` for ``scen``'s robots.

    Parameters
    ----------
    positions : mapping id -> (x, y, ...), optional
        Current positions (for a shape's slot assignment and default heading); robots without one use
        their scenario start.
    goal_in_force : bool
        False before the first goal: then explicit slots must name every robot.

    Raises
    ------
    GoalError
        Unknown robots or leader, a centre outside the arena, a shape that does not fit the number of
        robots, goals outside the arena, inside an obstacle or closer than ``d_min``.
    """
    ids = scen.ids
    leader = req.leader if req.leader is not None else scen.formation.leader
    if leader not in ids:
        raise GoalError(f"leader {leader!r} is not a robot; robots are {list(ids)}")
    pos = {r.id: (float(r.start[0]), float(r.start[1])) for r in scen.robots}
    for k, v in (positions or {}).items():
        if k in pos:
            pos[k] = (float(v[0]), float(v[1]))
    goals: dict[str, tuple[float, float]]
    if req.slots is not None:
        unknown = sorted(k for k in req.slots if k not in ids)
        if unknown:
            raise GoalError(f"slots for unknown robot(s) {unknown}; robots are {list(ids)}")
        if not goal_in_force:
            missing = [i for i in ids if i not in req.slots]
            if missing:
                raise GoalError(f"the first goal must give every robot a slot; missing {missing}")
        goals = {k: (float(v[0]), float(v[1])) for k, v in req.slots.items()}
    else:
        assert req.shape is not None and req.centre is not None
        a = scen.arena
        cx, cy = req.centre
        if not a.contains((cx, cy)):
            raise GoalError(
                f"centre ({cx:.3f}, {cy:.3f}) is outside the arena "
                f"x [{a.x_min}, {a.x_max}], y [{a.y_min}, {a.y_max}]"
            )
        extent = math.hypot(a.width, a.height)
        for rid in ids:
            px, py = pos[rid]
            if not (
                abs(px - 0.5 * (a.x_min + a.x_max)) <= extent
                and abs(py - 0.5 * (a.y_min + a.y_max)) <= extent
            ):
                raise GoalError(
                    f"{rid}'s measured position ({px:.3g}, {py:.3g}) is far outside the arena: no slot "
                    "assignment for a shape goal"
                )
        starts = np.array([pos[i] for i in ids])
        if req.heading is not None:
            heading = req.heading
        else:
            travel = np.array(req.centre) - starts.mean(axis=0)
            heading = math.atan2(travel[1], travel[0]) if float(np.linalg.norm(travel)) > 1e-9 else 0.0
        if req.spacing > extent:
            raise GoalError(f"spacing {req.spacing:g} m is larger than the arena (diagonal {extent:.2f} m)")
        try:
            slots = formation_slots(req.shape, len(ids), req.spacing, req.centre, heading)
        except FormationError as ex:
            raise GoalError(str(ex)) from None
        # slots by the obstacle-aware path lengths: nobody is sent the long way round an obstacle
        radii = np.array([scen.robot(i).radius for i in ids])
        lengths = path_lengths(scen.obstacles, scen.arena, starts, radii, slots) if scen.obstacles else None
        assign = assign_slots(starts, slots, lengths)
        goals = {rid: (float(slots[k][0]), float(slots[k][1])) for rid, k in zip(ids, assign, strict=True)}
    merged = {r.id: goals.get(r.id, (float(r.goal[0]), float(r.goal[1]))) for r in scen.robots}
    lg = merged[leader]
    offsets = {rid: (g[0] - lg[0], g[1] - lg[1]) for rid, g in merged.items() if rid != leader}
    formation = Formation(leader, MappingProxyType(offsets))
    try:
        new = scen.with_goals(goals, formation)
    except FormationError as ex:
        raise GoalError(str(ex)) from None
    return ResolvedGoal(req, MappingProxyType(goals), formation, new)


def goal_from_text(
    scen: Scenario,
    text: str,
    positions: Mapping[str, Sequence[float]] | None = None,
    goal_in_force: bool = True,
) -> ResolvedGoal:
    """Parse a ``/formation/goal`` message and resolve it (raises GoalError with the reason)."""
    req = parse_goal(text)
    try:
        return resolve_goal(scen, req, positions, goal_in_force)
    except GoalError as ex:
        raise GoalError(str(ex), req.goal_id) from None


def check_goal_message(
    scen: Scenario,
    message: bytes | str,
    positions: Mapping[str, Sequence[float]] | None = None,
    goal_in_force: bool = True,
) -> ResolvedGoal:
    """A goal message as received: the serialised ``std_msgs/String`` bytes, or its text.

    Raises
    ------
    GoalError
        And nothing else, whatever ``message`` holds: the reason for a rejection. An error that the
        checks did not foresee is reported as a GoalError too (its ``__cause__`` is the original
        exception), so a hostile goal can never stop the node that checks it.
    """
    try:
        text = message if isinstance(message, str) else goal_text_from_cdr(bytes(message))
        return goal_from_text(scen, text, positions, goal_in_force)
    except GoalError:
        raise
    except Exception as ex:
        raise GoalError(f"the goal could not be checked ({type(ex).__name__}: {ex})") from ex


@dataclass(frozen=True)
class InboxEntry:
    """A goal message taken from a :class:`GoalInbox`.

    Attributes
    ----------
    seq : int
        Arrival number (1 for the first goal message).
    message : bytes or str
        The message as received.
    received : float
        Arrival time, s (the clock the caller of :meth:`GoalInbox.put` uses).
    dropped : int
        Goals dropped so far, all of them older than this one (they arrived before it and were replaced
        before being checked).
    source : str
        Where it came from: ``topic`` (``/formation/goal``) or ``goal_pose`` (``/formation/goal_pose``,
        converted to its JSON goal by the callback).
    error : GoalError or None
        A goal that its callback already found invalid (a goal pose in the wrong frame): rejected with
        this reason when it is checked, counted like any other goal message.
    """

    seq: int
    message: bytes | str
    received: float
    dropped: int
    source: str = "topic"
    error: GoalError | None = None


class GoalInbox:
    """Newest-wins hand-off of goal messages between threads (thread-safe).

    :meth:`put` (the subscription callback) stores a message in O(1) and never blocks on anything but
    this object's own lock; :meth:`take` (the goal checker's thread) returns the newest message not yet
    taken. A message still waiting when a newer one arrives is dropped and counted, so that every
    arrival ends up checked or counted as dropped.
    """

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._pending: tuple[int, bytes | str, float, str, GoalError | None] | None = None
        self.arrived = 0
        self.dropped = 0

    def put(
        self, message: bytes | str, received: float, source: str = "topic", error: GoalError | None = None
    ) -> int:
        """Store ``message`` (arrived at ``received`` from ``source``; ``error``: already found invalid);
        returns its arrival number."""
        with self._cond:
            self.arrived += 1
            if self._pending is not None:
                self.dropped += 1
            self._pending = (self.arrived, message, received, source, error)
            self._cond.notify()
            return self.arrived

    def take(self, timeout: float | None = 0.0) -> InboxEntry | None:
        """The newest message not taken yet, waiting up to ``timeout`` s (None: forever) for one."""
        with self._cond:
            if self._pending is None and (timeout is None or timeout > 0):
                self._cond.wait(timeout)
            if self._pending is None:
                return None
            seq, message, received, source, error = self._pending
            self._pending = None
            return InboxEntry(seq, message, received, self.dropped, source, error)

    def wake(self) -> None:
        """Wake a thread waiting in :meth:`take` (it returns None): for shutdown."""
        with self._cond:
            self._cond.notify_all()


def scenario_goal(scen: Scenario, goal_id: str | None = None) -> GoalRequest:
    """The scenario's own goals and leader as an explicit-slots request (what ``formation-demo`` sends)."""
    return GoalRequest(
        slots=MappingProxyType({r.id: (float(r.goal[0]), float(r.goal[1])) for r in scen.robots}),
        leader=scen.formation.leader,
        goal_id=goal_id,
    )
