"""The driver's safety gate: when a robot must command zero velocity (pure).

:func:`safety_gate` returns a :class:`StopReason` or None (free to follow the plan). A robot stops when:

* it has no pose yet (``no_pose``) or its newest pose is older than ``pose_timeout_s`` (``pose_stale``);
* it has no plan (``no_plan``), its plan is older than ``plan_timeout_s`` (``plan_stale``) or its plan
  has ended (``plan_finished``);
* the emergency stop on ``/formation/estop`` is engaged (``estop``, checked first after ``shutdown``;
  set by the node until a release arrives);
* the driver is shutting down (``shutdown``, set by the node itself);
* just started, it does not know yet whether an e-stop stands (``starting``, checked last; set by the
  node until the first e-stop message or its start-up hold ends, see
  :func:`jetbot_driver.motors.estop_hold`).

Ages are checked both ways: by the message's stamp against the node's clock (the pose was captured, the
plan made, that long ago) and by the time since the message arrived. The first catches a source that
keeps sending old data (and base-station and robot clocks that disagree: synchronise them); the second
a stream that stops even when the clocks disagree.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum


class StopReason(str, Enum):
    """Why the driver commands zero velocity."""

    NO_POSE = "no_pose"
    POSE_STALE = "pose_stale"
    NO_PLAN = "no_plan"
    PLAN_STALE = "plan_stale"
    PLAN_FINISHED = "plan_finished"
    ESTOP = "estop"
    SHUTDOWN = "shutdown"
    STARTING = "starting"


@dataclass(frozen=True)
class Timeouts:
    """Ages beyond which the driver stops, s."""

    pose_timeout_s: float = field(
        default=0.5, metadata={"gt": 0.0, "doc": "newest pose older than this: stop, s"}
    )
    plan_timeout_s: float = field(default=1.5, metadata={"gt": 0.0, "doc": "plan older than this: stop, s"})


def safety_gate(
    now: float,
    timeouts: Timeouts,
    pose_stamp: float | None,
    pose_received: float | None,
    plan_stamp: float | None,
    plan_received: float | None,
    plan_end: float | None,
) -> StopReason | None:
    """The reason to stop at ``now`` (s, the node's clock), or None.

    Parameters
    ----------
    pose_stamp, pose_received : float or None
        Capture stamp of the newest pose and when it arrived, s (None: no pose yet).
    plan_stamp, plan_received : float or None
        The plan's header stamp (when it was made) and when it arrived, s (None: no plan yet).
    plan_end : float or None
        Due time of the plan's last pose, s.
    """
    if pose_stamp is None or pose_received is None:
        return StopReason.NO_POSE
    if max(now - pose_stamp, now - pose_received) > timeouts.pose_timeout_s:
        return StopReason.POSE_STALE
    if plan_stamp is None or plan_received is None or plan_end is None:
        return StopReason.NO_PLAN
    if max(now - plan_stamp, now - plan_received) > timeouts.plan_timeout_s:
        return StopReason.PLAN_STALE
    if now >= plan_end:
        return StopReason.PLAN_FINISHED
    return None
