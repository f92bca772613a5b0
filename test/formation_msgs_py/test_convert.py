"""Conversions between the planner's types and ROS messages (formation_msgs_py.convert)."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("geometry_msgs.msg", reason="ROS message packages (the ros extra) are not installed")

from formation_msgs_py.convert import (
    ConversionError,
    infer_inputs,
    markers_to_msg,
    path_from_arrays,
    path_to_arrays,
    plan_times_ns,
    plan_to_paths,
    pose_from_msg,
    pose_to_msg,
    quaternion_to_yaw,
    t0_ns_on_grid,
    twist_from_msg,
    twist_to_msg,
    yaw_to_quaternion,
)
from formation_msgs_py.markers import formation_markers
from formation_planner.dynamics import rollout
from formation_planner.plan import Plan

T0 = 1_797_000_000.25  # a ROS time, s


@pytest.mark.parametrize("th", [0.0, 1.0, -2.5, math.pi - 1e-9, 3.5])
def test_yaw_quaternion_round_trip(th):
    wrapped = (th + math.pi) % (2 * math.pi) - math.pi
    assert quaternion_to_yaw(*yaw_to_quaternion(th)) == pytest.approx(wrapped, abs=1e-9)


def test_pose_round_trip_keeps_the_stamp_to_the_nanosecond():
    msg = pose_to_msg(1.5, -0.25, 2.0, stamp_ns=1_797_000_000_123_456_789)
    assert msg.header.frame_id == "world"
    x, y, th, t = pose_from_msg(msg)
    assert (x, y, th) == pytest.approx((1.5, -0.25, 2.0))
    assert msg.header.stamp.sec == 1_797_000_000 and msg.header.stamp.nanosec == 123_456_789
    assert t == pytest.approx(1_797_000_000.123456789)


def test_bad_poses_are_rejected():
    msg = pose_to_msg(0.0, 0.0, 0.0, t=T0)
    msg.pose.position.x = float("nan")
    with pytest.raises(ConversionError, match="NaN"):
        pose_from_msg(msg)
    msg = pose_to_msg(0.0, 0.0, 0.0, t=T0, frame="map")
    with pytest.raises(ConversionError, match="frame 'map'"):
        pose_from_msg(msg)
    msg = pose_to_msg(0.0, 0.0, 0.0, t=T0)
    msg.pose.orientation.w = 0.0
    with pytest.raises(ConversionError, match="zero quaternion"):
        pose_from_msg(msg)


def test_plan_to_paths_stamps_every_pose_with_its_due_time_and_recovers_the_inputs():
    rng = np.random.default_rng(1)
    inputs = np.stack([rng.uniform(0, 0.3, (2, 16)), rng.uniform(-2, 2, (2, 16))], axis=2)
    x0 = np.array([[0.0, 0.0, 3.0], [1.0, 0.5, -3.0]])
    plan = Plan(("a", "b"), T0, 0.2, rollout(x0, inputs, 0.2), inputs)
    paths = plan_to_paths(plan)
    assert set(paths) == {"a", "b"}
    times_ns = plan_times_ns(T0, 0.2, 17)
    for r, rid in enumerate(plan.ids):
        msg = paths[rid]
        assert msg.header.frame_id == "world"
        assert [p.header.stamp.sec * 10**9 + p.header.stamp.nanosec for p in msg.poses] == times_ns
        times, states, inp = path_to_arrays(msg)
        assert times == pytest.approx(plan.times, abs=1e-6)
        assert states == pytest.approx(plan.states[r], abs=1e-9)  # headings unwrapped again
        assert inp == pytest.approx(inputs[r], abs=1e-6)  # Euler steps are inverted exactly


def test_a_trimmed_plan_keeps_the_exact_stamps_of_the_plan_it_was_cut_from():
    t0_ns = 1_797_232_051_624_473_553  # a pose stamp: not representable as a float of seconds
    rng = np.random.default_rng(2)
    inputs = np.stack([rng.uniform(0, 0.3, (1, 12)), rng.uniform(-1, 1, (1, 12))], axis=2)
    plan = Plan(("a",), t0_ns * 1e-9, 0.25, rollout(np.zeros((1, 3)), inputs, 0.25), inputs)
    sent = plan_to_paths(plan, t0_ns=t0_ns)["a"]
    cut = plan.trimmed(plan.t0 + 3 * 0.25 + 0.1)  # three whole steps dropped
    ns = t0_ns_on_grid(cut.t0, cut.dt, plan.t0, t0_ns)
    assert ns == t0_ns + 3 * 250_000_000
    kept = plan_to_paths(cut, t0_ns=ns)["a"]
    stamps = [p.header.stamp.sec * 10**9 + p.header.stamp.nanosec for p in sent.poses]
    assert [p.header.stamp.sec * 10**9 + p.header.stamp.nanosec for p in kept.poses][:10] == stamps[3:]
    rounded = plan_to_paths(cut)["a"].poses[0].header.stamp  # what rounding the float t0 gives
    assert rounded.sec * 10**9 + rounded.nanosec != ns
    # off the grid (half a step) or before the anchor: no exact stamp
    assert t0_ns_on_grid(plan.t0 + 0.125, 0.25, plan.t0, t0_ns) is None
    assert t0_ns_on_grid(plan.t0 - 0.25, 0.25, plan.t0, t0_ns) is None


def test_bad_paths_are_rejected():
    times = plan_times_ns(T0, 0.1, 3)
    states = np.zeros((3, 3))
    bad = path_from_arrays([times[0], times[0], times[2]], states)
    with pytest.raises(ConversionError, match="strictly increase"):
        path_to_arrays(bad)
    with pytest.raises(ConversionError, match="not stamped"):
        path_to_arrays(path_from_arrays([0, 1, 2], states))
    empty = path_from_arrays(times, states)
    empty.poses = []
    with pytest.raises(ConversionError, match="no poses"):
        path_to_arrays(empty)


def test_infer_inputs_of_a_turn_on_the_spot_is_pure_rotation():
    times = np.array([0.0, 0.5])
    states = np.array([[1.0, 1.0, 3.0], [1.0, 1.0, -3.0]])  # shorter arc: +0.283 rad
    assert infer_inputs(times, states) == pytest.approx(np.array([[0.0, (2 * math.pi - 6.0) / 0.5]]))


def test_twist_plain_and_stamped():
    assert twist_from_msg(twist_to_msg(0.2, -0.5)) == (0.2, -0.5)
    st = twist_to_msg(0.1, 0.3, stamped=True, stamp_ns=5_000_000_001, frame="base_link")
    assert type(st).__name__ == "TwistStamped" and st.header.frame_id == "base_link"
    assert st.header.stamp.sec == 5 and st.header.stamp.nanosec == 1
    assert twist_from_msg(st) == (0.1, 0.3)
    bad = twist_to_msg(float("inf"), 0.0)
    with pytest.raises(ConversionError):
        twist_from_msg(bad)


def test_markers_start_with_deleteall_and_cover_obstacles_plans_goals():
    specs = formation_markers(
        (-3.5, 3.5, -1.5, 1.5),
        [[[1, -0.4], [2, -0.4], [2, 0.6], [1, 0.6]]],
        ["a", "b"],
        [0.08, 0.08],
        {"a": (0.0, 0.0), "b": (1.0, 1.0)},
        {"a": [[0, 0, 0], [1, 0, 0]]},
    )
    msg = markers_to_msg(specs, 10**18)
    from visualization_msgs.msg import Marker

    assert msg.markers[0].action == Marker.DELETEALL
    by_ns: dict[str, list] = {}
    for m in msg.markers[1:]:
        by_ns.setdefault(m.ns, []).append(m)
    assert len(by_ns["obstacles"]) == 1 and len(by_ns["obstacles"][0].points) == 5  # closed outline
    assert len(by_ns["plans"]) == 1  # only robot a has a plan
    assert [m.type for m in by_ns["goals"]] == [Marker.CYLINDER] * 2
    assert by_ns["goals"][0].scale.x == pytest.approx(0.16)
    assert all(m.header.frame_id == "world" for m in msg.markers)


@pytest.mark.parametrize("midpoint", [False, True])
def test_infer_inputs_recovers_the_inputs_of_euler_and_midpoint_plans(midpoint: bool) -> None:
    """The MILP plans with midpoint steps, the CCILQ with Euler steps: the driver's feedforward must be
    the planned inputs for both (a projection on the start heading was cos(omega dt / 2) too slow)."""
    rng = np.random.default_rng(4)
    dt, n = 0.2, 14
    u = np.stack([rng.uniform(0.0, 0.3, n), rng.uniform(-2.0, 2.0, n)], axis=1)
    x = np.zeros((n + 1, 3))
    x[0] = [0.3, -0.2, 2.5]
    for k in range(n):  # the unicycle steps written out here, independently of formation_planner
        psi = x[k, 2] + (0.5 * dt * u[k, 1] if midpoint else 0.0)
        x[k + 1] = [
            x[k, 0] + dt * u[k, 0] * math.cos(psi),
            x[k, 1] + dt * u[k, 0] * math.sin(psi),
            x[k, 2] + dt * u[k, 1],
        ]
    times = 100.0 + dt * np.arange(n + 1)
    assert infer_inputs(times, x) == pytest.approx(u, abs=1e-9)
