"""The goal formation: a typed request and its wire form on ``/formation/goal`` (pure: no ROS import).

Custom ``.msg`` types cannot be built here, so the goal travels as a ``std_msgs/String`` whose ``data``
is one JSON object, which anyone with a stock ROS 2 install can send::

    ros2 topic pub --once /formation/goal std_msgs/msg/String \\
      "{data: '{\\"shape\\": \\"triangle\\", \\"centre\\": [-2.7, 0.2], \\"heading\\": 3.14}'}"
    ros2 topic pub --once /formation/goal std_msgs/msg/String \\
      "{data: '{\\"slots\\": {\\"jetbot1\\": [-2.5, 0.41], \\"jetbot2\\": [-2.5, -0.14],
      \\"jetbot3\\": [-3.0, 0.14]}}'}"

(the second command is one line in a shell; it is wrapped here.)

Keys (metres, radians; exactly one of ``shape`` and ``slots``):

=============  ==========================================================================================
key            meaning
=============  ==========================================================================================
``shape``      named shape: ``line``, ``column``, ``triangle``, ``diamond``, ``square``, ``V``; every robot
               gets a slot, assigned to minimise the total squared travel from the current poses
``centre``     ``[x, y]`` of the shape's centre (``center`` is accepted too); required with ``shape``
``heading``    direction the shape faces, rad from the world x axis (default: the direction from the
               robots' centroid to ``centre``)
``spacing``    distance between neighbouring slots, m (default 0.55)
``slots``      ``{robot_id: [x, y]}``: explicit goals; a subset of the robots is allowed once a goal is
               in force (the others keep theirs)
``leader``     robot id of the formation leader (default: the one in force)
``id``         optional string or integer echoed in ``/formation/status`` so a sender can match the answer
=============  ==========================================================================================

:func:`parse_goal` turns the text into a :class:`GoalRequest` or raises :class:`GoalError` with the
reason (bad JSON, unknown keys, wrong types, NaN or infinite numbers, non-positive spacing, unknown
shape). Whether the goal fits the arena, its obstacles and its robots is decided against a scenario by
the planner node (``formation_planner.ros.goals``).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

#: Named shapes (the values of ``formation_planner.shapes.FormationShape``; kept here so that the message
#: layer needs no solver stack; a test checks that the two agree).
SHAPES: tuple[str, ...] = ("line", "column", "triangle", "diamond", "square", "V")
#: Default distance between neighbouring slots of a shape, m (as in the scenario files).
DEFAULT_SPACING_M = 0.55
#: Longest goal text accepted, characters.
MAX_GOAL_CHARS = 65536
#: Robot ids are ROS namespaces (same rule as ``formation_planner.scenario.ROBOT_ID_PATTERN``).
ROBOT_ID_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")

_KEYS = frozenset({"shape", "centre", "center", "heading", "spacing", "slots", "leader", "id"})


class GoalError(ValueError):
    """A goal that cannot be used; the message says why (it goes to ``/formation/status``)."""


@dataclass(frozen=True)
class GoalRequest:
    """A goal formation: a named shape placed in the world, or explicit per-robot slots.

    Attributes
    ----------
    shape : str or None
        One of :data:`SHAPES` (None for explicit slots).
    centre : (x, y) or None
        Centre of the shape, m.
    heading : float or None
        Direction the shape faces, rad (None: from the robots' centroid towards the centre).
    spacing : float
        Distance between neighbouring slots of a shape, m.
    slots : mapping of robot id to (x, y), or None
        Explicit goals, m.
    leader : str or None
        Formation leader (None: keep the current one).
    goal_id : str or None
        The sender's tag, echoed in the status.
    """

    shape: str | None = None
    centre: tuple[float, float] | None = None
    heading: float | None = None
    spacing: float = DEFAULT_SPACING_M
    slots: Mapping[str, tuple[float, float]] | None = None
    leader: str | None = None
    goal_id: str | None = field(default=None)

    def __post_init__(self) -> None:
        if (self.shape is None) == (self.slots is None):
            raise GoalError("a goal needs exactly one of 'shape' and 'slots'")
        if self.shape is not None and self.centre is None:
            raise GoalError(f"a {self.shape!r} goal needs 'centre': [x, y]")

    @property
    def kind(self) -> str:
        """``"shape"`` or ``"slots"``."""
        return "shape" if self.shape is not None else "slots"

    def to_dict(self) -> dict[str, Any]:
        """The wire mapping (what :func:`parse_goal` reads back)."""
        d: dict[str, Any] = {}
        if self.shape is not None:
            assert self.centre is not None
            d["shape"] = self.shape
            d["centre"] = [self.centre[0], self.centre[1]]
            if self.heading is not None:
                d["heading"] = self.heading
            d["spacing"] = self.spacing
        else:
            assert self.slots is not None
            d["slots"] = {k: [v[0], v[1]] for k, v in self.slots.items()}
        if self.leader is not None:
            d["leader"] = self.leader
        if self.goal_id is not None:
            d["id"] = self.goal_id
        return d

    def to_json(self) -> str:
        """The ``std_msgs/String`` data of this goal."""
        return json.dumps(self.to_dict(), allow_nan=False)


def _reject_constant(name: str) -> float:
    raise GoalError(f"{name} is not a number: goal values must be finite")


def _number(v: Any, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise GoalError(f"{where} must be a number, got {v!r}")
    x = float(v)
    if not math.isfinite(x):
        raise GoalError(f"{where} must be finite, got {v!r}")
    return x


def _point(v: Any, where: str) -> tuple[float, float]:
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        raise GoalError(f"{where} must be [x, y], got {v!r}")
    return _number(v[0], f"{where}[0]"), _number(v[1], f"{where}[1]")


def _robot_id(v: Any, where: str) -> str:
    if not isinstance(v, str) or not ROBOT_ID_RE.match(v):
        raise GoalError(f"{where} must be a robot id (letter, then letters, digits or _), got {v!r}")
    return v


def goal_from_mapping(d: Any) -> GoalRequest:
    """A :class:`GoalRequest` from the wire mapping; raises :class:`GoalError` naming key and value."""
    if not isinstance(d, Mapping):
        raise GoalError(f"a goal must be a JSON object, got {type(d).__name__}: {d!r}"[:300])
    unknown = sorted(str(k) for k in d if k not in _KEYS)
    if unknown:
        raise GoalError(f"unknown goal key(s) {unknown}; allowed keys are {sorted(_KEYS)}")
    goal_id = d.get("id")
    if goal_id is not None:
        if isinstance(goal_id, bool) or not isinstance(goal_id, (str, int)):
            raise GoalError(f"id must be a string or an integer, got {goal_id!r}")
        goal_id = str(goal_id)
    leader = _robot_id(d["leader"], "leader") if d.get("leader") is not None else None
    has_shape, has_slots = "shape" in d, "slots" in d
    if has_shape == has_slots:
        raise GoalError(
            "a goal needs exactly one of 'shape' (with 'centre') and 'slots' ({robot_id: [x, y]}), got "
            + ("both" if has_shape else f"neither (keys {sorted(d)})")
        )
    if has_slots:
        for k in ("centre", "center", "heading", "spacing"):
            if k in d:
                raise GoalError(f"'{k}' belongs to a 'shape' goal, not to explicit 'slots'")
        raw = d["slots"]
        if not isinstance(raw, Mapping) or not raw:
            raise GoalError(f"slots must be a non-empty object {{robot_id: [x, y]}}, got {raw!r}")
        slots = {_robot_id(k, "slots key"): _point(v, f"slots.{k}") for k, v in raw.items()}
        return GoalRequest(slots=MappingProxyType(slots), leader=leader, goal_id=goal_id)
    shape = d["shape"]
    if not isinstance(shape, str):
        raise GoalError(f"shape must be one of {list(SHAPES)}, got {shape!r}")
    canonical = {s.lower(): s for s in SHAPES}.get(shape.lower())
    if canonical is None:
        raise GoalError(f"unknown shape {shape!r}; known shapes are {list(SHAPES)}")
    if "centre" in d and "center" in d:
        raise GoalError("give 'centre' or 'center', not both")
    ckey = "centre" if "centre" in d else "center"
    if ckey not in d:
        raise GoalError(f"a {canonical!r} goal needs 'centre': [x, y]")
    centre = _point(d[ckey], ckey)
    heading = _number(d["heading"], "heading") if d.get("heading") is not None else None
    spacing = _number(d.get("spacing", DEFAULT_SPACING_M), "spacing")
    if spacing <= 0:
        raise GoalError(f"spacing must be > 0 m, got {spacing}")
    return GoalRequest(
        shape=canonical, centre=centre, heading=heading, spacing=spacing, leader=leader, goal_id=goal_id
    )


def parse_goal(text: str) -> GoalRequest:
    """Parse the JSON text of a ``/formation/goal`` message.

    Raises
    ------
    GoalError
        For text that is not one JSON object, or whose keys or values are wrong (the message names
        the key and the value).
    """
    if not isinstance(text, str):
        raise GoalError(f"goal data must be text, got {type(text).__name__}")
    if len(text) > MAX_GOAL_CHARS:
        raise GoalError(f"goal text is {len(text)} characters long, more than {MAX_GOAL_CHARS}")
    if not text.strip():
        raise GoalError("goal text is empty")
    try:
        data = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as ex:
        raise GoalError(f"goal is not valid JSON ({ex.msg} at line {ex.lineno} column {ex.colno})") from None
    return goal_from_mapping(data)


def slots_goal(
    slots: Mapping[str, tuple[float, float] | list[float]],
    leader: str | None = None,
    goal_id: str | None = None,
) -> GoalRequest:
    """A goal of explicit slots (validated like a received one)."""
    d: dict[str, Any] = {"slots": {k: list(v) for k, v in slots.items()}}
    if leader is not None:
        d["leader"] = leader
    if goal_id is not None:
        d["id"] = goal_id
    return goal_from_mapping(d)
