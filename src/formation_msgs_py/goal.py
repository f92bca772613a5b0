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

Hostile input: anyone on the lab's ROS domain can publish a goal, so :func:`parse_goal` raises nothing
but :class:`GoalError`, whatever the text. Before any parsing it bounds the text to
:data:`MAX_GOAL_BYTES` bytes of UTF-8, the nesting of arrays and objects to :data:`MAX_GOAL_DEPTH`
levels and every number to :data:`MAX_NUMBER_CHARS` characters (so ``"[" * 1000`` and a 5,000-digit
number are plain rejections, not a ``RecursionError`` or ``ValueError``); it rejects duplicate keys and
lone UTF-16 surrogates (raw or ``\\ud800`` escapes), and :func:`goal_text_from_cdr` reads a goal
straight from the serialised ``std_msgs/String`` bytes (the planner subscribes raw, so a malformed or
non-UTF-8 message is rejected with a reason instead of being replaced or failing in the executor).
"""

from __future__ import annotations

import itertools
import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Literal

#: Named shapes (the values of ``formation_planner.shapes.FormationShape``; kept here so that the message
#: layer needs no solver stack; a test checks that the two agree).
SHAPES: tuple[str, ...] = ("line", "column", "triangle", "diamond", "square", "V")
#: Default distance between neighbouring slots of a shape, m (as in the scenario files).
DEFAULT_SPACING_M = 0.55
#: Longest goal text accepted, bytes of UTF-8.
MAX_GOAL_BYTES = 65536
#: Deepest nesting of arrays and objects accepted (a goal needs 3: ``{"slots": {"id": [x, y]}}``).
MAX_GOAL_DEPTH = 8
#: Longest number accepted, characters (a float64 needs at most 24: sign, 17 digits, point, exponent).
MAX_NUMBER_CHARS = 32
#: Longest ``id`` accepted, characters (it is echoed in every status message).
MAX_ID_CHARS = 128
#: Longest rejection reason, characters (a reason quotes parts of the goal).
MAX_REASON_CHARS = 400
#: Robot ids are ROS namespaces (same rule as ``formation_planner.scenario.ROBOT_ID_PATTERN``).
ROBOT_ID_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")

_KEYS = frozenset({"shape", "centre", "center", "heading", "spacing", "slots", "leader", "id"})


class GoalError(ValueError):
    """A goal that cannot be used; the message says why (it goes to ``/formation/status``).

    ``goal_id`` is the goal's ``id`` when the text was read far enough to find a valid one (so that the
    sender can match the rejection), else None.
    """

    def __init__(self, message: str, goal_id: str | None = None) -> None:
        if len(message) > MAX_REASON_CHARS:
            message = message[: MAX_REASON_CHARS - 3] + "..."
        super().__init__(message)
        self.goal_id = goal_id


def _short(v: Any, limit: int = 80) -> str:
    """``repr(v)``, cut to ``limit`` characters (rejection reasons quote values from hostile input)."""
    r = repr(v)
    return r if len(r) <= limit else r[: limit - 3] + "..."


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
        raise GoalError(f"{where} must be a number, got {_short(v)}")
    x = float(v)
    if not math.isfinite(x):
        raise GoalError(f"{where} must be finite, got {_short(v)}")
    return x


def _point(v: Any, where: str) -> tuple[float, float]:
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        raise GoalError(f"{where} must be [x, y], got {_short(v)}")
    return _number(v[0], f"{where}[0]"), _number(v[1], f"{where}[1]")


def _robot_id(v: Any, where: str) -> str:
    if not isinstance(v, str) or not ROBOT_ID_RE.match(v):
        raise GoalError(f"{where} must be a robot id (letter, then letters, digits or _), got {_short(v)}")
    return v


def goal_from_mapping(d: Any) -> GoalRequest:
    """A :class:`GoalRequest` from the wire mapping; raises :class:`GoalError` naming key and value."""
    if not isinstance(d, Mapping):
        raise GoalError(f"a goal must be a JSON object, got {type(d).__name__}: {_short(d)}")
    unknown = sorted(str(k) for k in d if k not in _KEYS)
    if unknown:
        raise GoalError(f"unknown goal key(s) {_short(unknown, 120)}; allowed keys are {sorted(_KEYS)}")
    goal_id = d.get("id")
    if goal_id is not None:
        if isinstance(goal_id, bool) or not isinstance(goal_id, (str, int)):
            raise GoalError(f"id must be a string or an integer, got {_short(goal_id)}")
        goal_id = str(goal_id)
        if len(goal_id) > MAX_ID_CHARS:
            raise GoalError(f"id must be at most {MAX_ID_CHARS} characters, got {len(goal_id)}")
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
            raise GoalError(f"slots must be a non-empty object {{robot_id: [x, y]}}, got {_short(raw)}")
        slots = {_robot_id(k, "slots key"): _point(v, f"slots.{k}") for k, v in raw.items()}
        return GoalRequest(slots=MappingProxyType(slots), leader=leader, goal_id=goal_id)
    shape = d["shape"]
    if not isinstance(shape, str):
        raise GoalError(f"shape must be one of {list(SHAPES)}, got {_short(shape)}")
    canonical = {s.lower(): s for s in SHAPES}.get(shape.lower())
    if canonical is None:
        raise GoalError(f"unknown shape {_short(shape)}; known shapes are {list(SHAPES)}")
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


#: A JSON string (an unterminated one runs to the end: the scan never backtracks).
_STRING_RE = re.compile(r'"[^"\\]*(?:\\.[^"\\]*)*"?', re.DOTALL)
#: A run of number characters outside strings, longer than :data:`MAX_NUMBER_CHARS`.
_LONG_NUMBER_RE = re.compile(rf"[-+0-9.eE]{{{MAX_NUMBER_CHARS + 1},}}")
_DEPTH_STEP = {"[": 1, "{": 1, "]": -1, "}": -1}
_NOT_BRACKET = re.compile(r"[^\[\]{}]+")


def check_goal_text(text: str) -> bytes:
    """Bound the goal text before it is parsed; returns its UTF-8 bytes.

    Checks, in this order, each in time linear in the text: at most :data:`MAX_GOAL_BYTES` bytes of
    UTF-8 (lone surrogates cannot be encoded and are refused), arrays and objects nested at most
    :data:`MAX_GOAL_DEPTH` deep, no number longer than :data:`MAX_NUMBER_CHARS` characters.

    Raises
    ------
    GoalError
        Naming the bound that was exceeded.
    """
    if not isinstance(text, str):
        raise GoalError(f"goal data must be text, got {type(text).__name__}")
    if len(text) > MAX_GOAL_BYTES:
        raise GoalError(f"goal text is {len(text)} characters long, more than {MAX_GOAL_BYTES} bytes")
    try:
        data = text.encode("utf-8")
    except UnicodeEncodeError as ex:
        raise GoalError(
            f"goal text contains a lone surrogate U+{ord(text[ex.start]):04X} at character {ex.start}"
        ) from None
    if len(data) > MAX_GOAL_BYTES:
        raise GoalError(f"goal text is {len(data)} bytes long, more than {MAX_GOAL_BYTES}")
    bare = _STRING_RE.sub('""', text)  # strings cannot hold brackets or numbers that count
    depth = max(itertools.accumulate(map(_DEPTH_STEP.__getitem__, _NOT_BRACKET.sub("", bare))), default=0)
    if depth > MAX_GOAL_DEPTH:
        raise GoalError(f"goal nests arrays or objects {depth} levels deep, more than {MAX_GOAL_DEPTH}")
    long = _LONG_NUMBER_RE.search(bare)
    if long is not None:
        n = len(long.group())
        raise GoalError(f"goal has a number {n} characters long, more than {MAX_NUMBER_CHARS}")
    return data


def _json_object(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    d: dict[str, Any] = {}
    for k, v in pairs:
        if k in d:
            raise GoalError(f"duplicate key {_short(k)} in a goal object")
        d[k] = v
    return d


def _json_int(s: str) -> int:
    if len(s) > MAX_NUMBER_CHARS:  # unreachable after check_goal_text; kept at the parser too
        raise GoalError(f"goal has a number {len(s)} characters long, more than {MAX_NUMBER_CHARS}")
    return int(s)


def _check_strings(v: Any, where: str = "goal") -> None:
    """Refuse lone surrogates from ``\\udXXX`` escapes (depth is bounded by :func:`check_goal_text`)."""
    if isinstance(v, str):
        try:
            v.encode("utf-8")
        except UnicodeEncodeError as ex:
            raise GoalError(f"{where} contains a lone surrogate U+{ord(v[ex.start]):04X}") from None
    elif isinstance(v, dict):
        for k, x in v.items():
            _check_strings(k, f"{where}: a key")
            _check_strings(x, f"{where}.{k}" if len(where) < 60 else where)
    elif isinstance(v, list):
        for x in v:
            _check_strings(x, where)


def load_goal_json(text: str) -> Any:
    """The JSON value of a goal text, within the bounds of :func:`check_goal_text` (any JSON value:
    :func:`goal_from_mapping` checks that it is an object).

    Raises
    ------
    GoalError
        For text outside the bounds, invalid JSON, NaN or infinite constants, duplicate keys or lone
        surrogates.
    """
    check_goal_text(text)
    if not text.strip():
        raise GoalError("goal text is empty")
    try:
        data = json.loads(
            text, parse_constant=_reject_constant, object_pairs_hook=_json_object, parse_int=_json_int
        )
    except json.JSONDecodeError as ex:
        raise GoalError(f"goal is not valid JSON ({ex.msg} at line {ex.lineno} column {ex.colno})") from None
    except (ValueError, RecursionError) as ex:  # GoalError from the hooks passes through here too
        if isinstance(ex, GoalError):
            raise
        raise GoalError(f"goal cannot be read as JSON: {type(ex).__name__}: {ex}") from None
    _check_strings(data)
    return data


def _id_of(d: Any) -> str | None:
    """The ``id`` of a goal mapping when it is a valid one, else None."""
    if not isinstance(d, Mapping):
        return None
    v = d.get("id")
    if isinstance(v, bool) or not isinstance(v, (str, int)):
        return None
    s = str(v)
    return s if 0 < len(s) <= MAX_ID_CHARS else None


def goal_id_of(text: str) -> str | None:
    """The ``id`` of a goal text when it can be read (within the bounds of :func:`check_goal_text`)
    and is valid, else None; never raises."""
    try:
        return _id_of(load_goal_json(text))
    except GoalError:
        return None


def parse_goal(text: str) -> GoalRequest:
    """Parse the JSON text of a ``/formation/goal`` message.

    Raises
    ------
    GoalError
        For any text that is not one bounded JSON object of a valid goal (see the module docstring):
        the message names the bound, the key or the value; ``goal_id`` carries the goal's ``id`` when it
        could be read. Nothing else is raised, whatever the text.
    """
    data = load_goal_json(text)
    try:
        return goal_from_mapping(data)
    except GoalError as ex:
        raise GoalError(str(ex), _id_of(data)) from None


def goal_text_from_cdr(data: bytes) -> str:
    """The text of a serialised ``std_msgs/String`` (the bytes a raw subscription receives).

    The layout is CDR: a 4-byte encapsulation header (``00 01``: little endian, ``00 00``: big endian;
    XCDR2's ``00 07``/``00 06`` are read the same way), the string's length including its NUL as a
    uint32, the bytes, the NUL, and at most 3 bytes of padding.

    Raises
    ------
    GoalError
        For a message longer than :data:`MAX_GOAL_BYTES` (checked first, before anything is decoded),
        truncated or malformed bytes, or text that is not UTF-8 (with the offset of the first bad byte).
    """
    n = len(data)
    if n > MAX_GOAL_BYTES + 12:
        raise GoalError(f"goal message is {n} bytes long, more than {MAX_GOAL_BYTES}")
    if n < 8:
        raise GoalError(f"goal message is {n} bytes long: too short for a serialised std_msgs/String")
    head = bytes(data[:2])
    if head in (b"\x00\x01", b"\x00\x07"):
        order: Literal["little", "big"] = "little"
    elif head in (b"\x00\x00", b"\x00\x06"):
        order = "big"
    else:
        raise GoalError(f"goal message has an unknown CDR encapsulation {head.hex()}")
    length = int.from_bytes(data[4:8], order)
    if length > n - 8:
        raise GoalError(f"goal message is truncated: its text claims {length} bytes, {n - 8} follow")
    body = bytes(data[8 : 8 + length])
    rest = bytes(data[8 + length :])
    if len(rest) > 3 or rest.strip(b"\x00"):
        raise GoalError(f"goal message has {len(rest)} unexpected bytes after its text")
    if body.endswith(b"\x00"):
        body = body[:-1]
    elif length:
        raise GoalError("goal message text is not NUL-terminated")
    if b"\x00" in body:
        raise GoalError(f"goal text contains a NUL byte at offset {body.index(0)}")
    try:
        return body.decode("utf-8")
    except UnicodeDecodeError as ex:
        raise GoalError(f"goal text is not UTF-8: byte 0x{body[ex.start]:02x} at offset {ex.start}") from None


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
