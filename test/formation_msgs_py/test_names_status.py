"""Topic names, QoS settings and the status schema (pure modules of formation_msgs_py)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from formation_msgs_py import names
from formation_msgs_py.status import PlannerState, PlannerStatus, rolling_figures


def test_every_topic_is_in_the_docstring_table():
    doc = names.__doc__ or ""
    for kind in names.ROBOT_TOPICS:
        assert f"``/<id>/{kind}``" in doc
    for topic in names.FORMATION_TOPICS:
        assert f"``{topic}``" in doc


def test_topic_info_and_subscription_qos():
    assert names.topic_info("/jetbot1/pose") == (names.POSE_TYPE, names.POSE_QOS)
    assert names.topic_info("/formation/status")[0] == names.STRING_TYPE
    assert names.topic_info("/jetbot1/unknown") is None
    sub = names.subscription_qos(names.STATUS_QOS)
    assert sub.reliable and not sub.transient_local and sub.depth == names.STATUS_QOS.depth
    # where a late joiner must see the last message, the subscriber is transient local too
    for latched in (names.GOAL_QOS, names.ESTOP_QOS):
        sub = names.subscription_qos(latched)
        assert sub.reliable and sub.transient_local and sub.depth == latched.depth
    assert names.topic_info(names.ESTOP_TOPIC) == (names.BOOL_TYPE, names.ESTOP_QOS)
    for volatile in (
        names.POSE_QOS,
        names.CMD_QOS,
        names.PLAN_QOS,
        names.DRIVER_STATUS_QOS,
        names.MARKERS_QOS,
    ):
        assert not names.subscription_qos(volatile).transient_local
    assert names.robot_topics(["a", "b"]) == [
        "/a/pose",
        "/a/plan",
        "/a/cmd_vel",
        "/b/pose",
        "/b/plan",
        "/b/cmd_vel",
    ]


def test_message_layer_imports_without_ros():
    code = (
        "import sys; sys.modules['rclpy'] = None\n"
        "import formation_msgs_py.names, formation_msgs_py.goal, formation_msgs_py.status\n"
        "import formation_msgs_py.markers, formation_msgs_py.convert\n"
        "import jetbot_driver.controller, jetbot_driver.core, jetbot_driver.kinematics\n"
        "import jetbot_driver.safety, jetbot_driver.motors, jetbot_driver.health\n"
        "import jetbot_driver.motor_settings\n"
        "import jetbot_driver.backends, jetbot_driver.cli, jetbot_driver.motors_cli\n"
        "import formation_planner.ros.supervisor, formation_planner.ros.simlab, formation_planner.ros.goals\n"
        "import formation_planner.ros.tracking, formation_planner.ros.goal_state\n"
        "import formation_planner.ros.health\n"
        "import formation_planner.ros.stops\n"
        "import formation_planner.ros.report\n"
        "assert 'rclpy' not in [m for m in sys.modules if sys.modules[m] is not None]\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr


def test_status_round_trip():
    st = PlannerStatus(
        state=PlannerState.HOLDING,
        reason="stale pose from jetbot2",
        stamp=1797000000.5,
        planner="milp",
        robots=("jetbot1", "jetbot2"),
        stale=("jetbot2",),
        goal={"seq": 1, "id": "g", "goals": {"jetbot1": [0.0, 0.0]}},
        last_rejection={"seq": 2, "id": None, "reason": "bad", "at": 1.0},
        replan={"seq": 3, "t0": 1.0, "status": "optimal", "solve_ms": 12.5, "message": ""},
        solve_ms=rolling_figures([10.0, 20.0, 30.0]),
        goal_errors_m={"jetbot1": 0.25},
        estop=True,
        uncontrolled={"jetbot2": {"v": [0.1, -0.2], "position_error_m": 0.3, "velocity_error_mps": 0.4}},
    )
    back = PlannerStatus.from_json(st.to_json())
    assert back.estop and back.uncontrolled["jetbot2"]["v"] == [0.1, -0.2]
    assert back.to_dict() == st.to_dict()
    assert back.state is PlannerState.HOLDING and back.stale == ("jetbot2",)
    with pytest.raises(ValueError, match="schema"):
        PlannerStatus.from_dict({"schema": "other", "state": "planning"})


def test_rolling_figures():
    assert rolling_figures([]) == {"count": 0, "last": None, "median": None, "p95": None, "max": None}
    f = rolling_figures([5.0, 1.0, 3.0, 2.0])
    assert (f["count"], f["last"], f["median"], f["max"]) == (4, 2.0, 2.5, 5.0)


def test_diagnostics_levels_and_message() -> None:
    from formation_msgs_py.diagnostics import DiagnosticReport, Level, key_value, worst

    assert worst([]) is Level.OK
    assert worst([Level.OK, Level.WARN]) is Level.WARN
    assert worst([Level.WARN, Level.STALE, Level.OK]) is Level.STALE
    assert worst([Level.STALE, Level.ERROR]) is Level.ERROR
    assert key_value(0.123456) == "0.1235" and key_value(None) == "-" and key_value(True) == "true"
    assert key_value([1.0, 2.5]) == "[1, 2.5]"
    rep = DiagnosticReport(
        "/jetbot1/jetbot_driver", "jetbot1", Level.STALE, "pose stale", {"pose_age_s": 0.61}
    )
    assert rep.key_values() == [("pose_age_s", "0.61")]
    from formation_msgs_py.convert import diagnostics_to_msg

    msg = diagnostics_to_msg([rep], 1_500_000_000_123)
    (st,) = msg.status
    assert st.level == bytes([3]) and st.name == "/jetbot1/jetbot_driver" and st.hardware_id == "jetbot1"
    assert [(kv.key, kv.value) for kv in st.values] == [("pose_age_s", "0.61")]
    assert msg.header.stamp.sec == 1500 and msg.header.stamp.nanosec == 123
