"""The driver's safety gate (jetbot_driver.safety): every reason to command zero."""

from __future__ import annotations

import pytest

from jetbot_driver.safety import StopReason, Timeouts, safety_gate

T = Timeouts(pose_timeout_s=0.5, plan_timeout_s=1.5)
NOW = 100.0


def gate(pose=(99.9, 99.95), plan=(99.5, 99.6), end=105.0):
    return safety_gate(NOW, T, pose[0], pose[1], plan[0], plan[1], end)


def test_fresh_pose_and_plan_may_move():
    assert gate() is None


@pytest.mark.parametrize(
    ("kwargs", "reason"),
    [
        ({"pose": (None, None)}, StopReason.NO_POSE),
        ({"pose": (99.4, 99.95)}, StopReason.POSE_STALE),  # captured too long ago
        ({"pose": (99.95, 99.4)}, StopReason.POSE_STALE),  # arrived too long ago (clock skew hides the age)
        ({"plan": (None, None), "end": None}, StopReason.NO_PLAN),
        ({"plan": (98.4, 99.9)}, StopReason.PLAN_STALE),
        ({"plan": (99.9, 98.4)}, StopReason.PLAN_STALE),
        ({"end": 99.99}, StopReason.PLAN_FINISHED),
    ],
)
def test_each_reason_to_stop(kwargs, reason):
    assert gate(**kwargs) is reason


def test_pose_is_checked_before_the_plan():
    assert gate(pose=(90.0, 90.0), plan=(None, None), end=None) is StopReason.POSE_STALE
