"""Typed goals: a ``geometry_msgs/PoseStamped`` on ``/formation/goal_pose`` as a goal formation (pure).

RViz's and Foxglove's "2D Goal Pose" tools publish a ``PoseStamped`` in their fixed (display) frame:
where the user clicked, facing where they dragged. The planner places the current formation shape
there: its centre at the pose, facing the pose's heading. Shape, spacing and leader are the planner's
parameters ``goal_pose.shape``, ``goal_pose.spacing_m`` and ``goal_pose.leader`` (set them while it
runs; the last accepted JSON ``shape`` goal on ``/formation/goal`` sets them too). The request is then
checked like a JSON goal (:func:`formation_msgs_py.goal.goal_from_mapping`, and against the arena, the
obstacles and the robots by the planner).

:func:`goal_from_pose` takes numbers (frame id, position, orientation) and returns a
:class:`~formation_msgs_py.goal.GoalRequest` or raises :class:`~formation_msgs_py.goal.GoalError` with
the reason: a frame other than ``world``, a NaN or infinite value, a zero quaternion, or an orientation
that is not a rotation about the vertical (a 3D pose tilted more than :data:`MAX_TILT_RAD`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from .goal import GoalError, GoalRequest, goal_from_mapping
from .names import WORLD_FRAME

#: Largest tilt of a goal pose's orientation from a rotation about z, rad (10 degrees).
MAX_TILT_RAD = math.radians(10.0)


def yaw_of(qx: float, qy: float, qz: float, qw: float) -> float:
    """Heading (rotation about z) of a quaternion, rad."""
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def goal_from_pose(
    frame_id: str,
    position: Sequence[float],
    orientation: Sequence[float],
    shape: str,
    spacing_m: float,
    leader: str | None = None,
    goal_id: str | None = None,
) -> GoalRequest:
    """The goal of a goal pose: ``shape`` centred at ``position`` (x, y; z is ignored), facing the
    heading of ``orientation`` (x, y, z, w quaternion).

    Raises
    ------
    GoalError
        Naming what is wrong with the pose (frame, values, orientation) or with the shape settings.
    """
    frame = str(frame_id)
    if frame.lstrip("/") != WORLD_FRAME:
        raise GoalError(
            f"goal pose in frame {frame!r}, not {WORLD_FRAME!r}: set the tool's fixed frame (RViz) or "
            f"display frame (Foxglove) to {WORLD_FRAME}"
        )
    values = [float(v) for v in (*position, *orientation)]
    if len(values) != 7:
        raise GoalError(f"a goal pose has 3 position and 4 orientation values, got {len(values)}")
    names = ("position.x", "position.y", "position.z", "orientation.x", "orientation.y", "orientation.z")
    for name, v in zip((*names, "orientation.w"), values, strict=True):
        if not math.isfinite(v):
            raise GoalError(f"goal pose {name} is {v!r}: goal values must be finite")
    x, y, _z, qx, qy, qz, qw = values
    norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if norm < 1e-6:
        raise GoalError("goal pose orientation is the zero quaternion: no heading")
    qx, qy, qz, qw = qx / norm, qy / norm, qz / norm, qw / norm
    tilt = 2.0 * math.asin(min(1.0, math.sqrt(qx * qx + qy * qy)))
    if tilt > MAX_TILT_RAD:
        raise GoalError(
            f"goal pose orientation tilts {math.degrees(tilt):.0f} degrees from the floor: a goal pose "
            "turns about the vertical only (a 2D goal)"
        )
    d: dict[str, object] = {
        "shape": shape,
        "centre": [x, y],
        "heading": yaw_of(qx, qy, qz, qw),
        "spacing": spacing_m,
    }
    if leader is not None:
        d["leader"] = leader
    if goal_id is not None:
        d["id"] = goal_id
    return goal_from_mapping(d)
