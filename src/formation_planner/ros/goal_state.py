"""The planner's state file: the last accepted goal, so that a restarted planner resumes it (no ROS).

The file is one JSON object, schema ``formation_goal_state/1``::

    {"schema": "formation_goal_state/1", "saved_at": 1797000000.0, "scenario": "seed_4",
     "robots": ["jetbot1", "jetbot2", "jetbot3"],
     "goal": "{\\"slots\\": {...}, \\"leader\\": \\"jetbot1\\", \\"id\\": \\"g1\\"}"}

``goal`` is the goal in force as explicit slots for every robot (the wire form of
:mod:`formation_msgs_py.goal`), so that resuming it does not depend on where the robots are (a shape
goal's slots are assigned from the robots' positions when it is accepted). ``saved_at`` is wall-clock
time (s since the epoch): the planner rewrites the file while a goal is in force, so its age says how
long ago a planner last had that goal. Writes are atomic (a temporary file renamed over the old one).

Entry points: :func:`goal_state_path`, :func:`save_goal_state`, :func:`load_goal_state`, :class:`SavedGoal`.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

GOAL_STATE_SCHEMA = "formation_goal_state/1"


class GoalStateError(ValueError):
    """A state file that cannot be read back; the message names the file and what is wrong."""


@dataclass(frozen=True)
class SavedGoal:
    """A goal kept for a restart: scenario name, robot ids, the goal's wire text, wall time saved (s)."""

    scenario: str
    robots: tuple[str, ...]
    goal_text: str
    saved_at: float

    def to_json(self) -> str:
        return json.dumps(
            {
                "schema": GOAL_STATE_SCHEMA,
                "saved_at": self.saved_at,
                "scenario": self.scenario,
                "robots": list(self.robots),
                "goal": self.goal_text,
            }
        )


def goal_state_path(value: str, env: Mapping[str, str] | None = None) -> Path | None:
    """The state file a ``goal_state_file`` parameter names: ``auto`` (per ROS domain under
    ``$XDG_STATE_HOME/formation-stack``, default ``~/.local/state``), a path, or None for ``""``."""
    e = os.environ if env is None else env
    if value == "":
        return None
    if value != "auto":
        return Path(value).expanduser()
    base = Path(e.get("XDG_STATE_HOME") or Path.home() / ".local" / "state").expanduser()
    return base / "formation-stack" / f"planner_goal_domain{e.get('ROS_DOMAIN_ID', '0') or '0'}.json"


def save_goal_state(path: Path, saved: SavedGoal) -> None:
    """Write ``saved`` to ``path`` atomically (creating the directory); raises OSError."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(saved.to_json())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def load_goal_state(path: Path) -> SavedGoal | None:
    """The goal kept in ``path``, or None when there is no such file.

    Raises
    ------
    GoalStateError
        When the file cannot be read or is not a ``formation_goal_state/1`` object.
    """
    try:
        text = path.read_text()
    except FileNotFoundError:
        return None
    except OSError as ex:
        raise GoalStateError(f"{path}: cannot read: {ex}") from None
    try:
        d = json.loads(text)
    except ValueError as ex:
        raise GoalStateError(f"{path}: not JSON ({ex})") from None
    if not isinstance(d, dict) or d.get("schema") != GOAL_STATE_SCHEMA:
        raise GoalStateError(f"{path}: not a {GOAL_STATE_SCHEMA} file")
    saved_at, goal, robots = d.get("saved_at"), d.get("goal"), d.get("robots")
    if not (
        isinstance(saved_at, (int, float)) and not isinstance(saved_at, bool) and math.isfinite(saved_at)
    ):
        raise GoalStateError(f"{path}: saved_at must be a number, got {saved_at!r}")
    if not isinstance(goal, str):
        raise GoalStateError(f"{path}: goal must be the goal's JSON text, got {type(goal).__name__}")
    if not (isinstance(robots, list) and all(isinstance(r, str) for r in robots)):
        raise GoalStateError(f"{path}: robots must be a list of robot ids")
    return SavedGoal(str(d.get("scenario", "")), tuple(robots), goal, float(saved_at))
