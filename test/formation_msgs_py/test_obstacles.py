"""The obstacle topic's wire form: conversion round trip and validation (pure, no DDS).

The MarkerArray messages are built with the ROS message classes (the wheels are installed with the
test extra), so the readers see exactly what a subscription gives them.
"""

from __future__ import annotations

import math

import pytest
from geometry_msgs.msg import Point
from visualization_msgs.msg import Marker, MarkerArray

from formation_msgs_py.convert import obstacle_from_marker, obstacles_from_msg, obstacles_to_msg
from formation_msgs_py.obstacles import (
    MAX_MARKERS,
    MAX_VERTICES,
    ObstacleAction,
    ObstacleError,
    add_update,
    check_polygon,
    delete_all_update,
    delete_update,
    format_text,
    parse_text,
    split_name,
)

SQUARE = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]


def _strip(points: list[tuple[float, float]], **kw: object) -> Marker:
    m = Marker()
    m.header.frame_id = str(kw.get("frame", "world"))
    m.ns = str(kw.get("ns", "box"))
    m.id = int(kw.get("id", 0))  # type: ignore[call-overload]
    m.type = Marker.LINE_STRIP
    m.action = int(kw.get("action", Marker.ADD))  # type: ignore[call-overload]
    m.pose.orientation.w = 1.0
    m.points = [Point(x=float(x), y=float(y), z=0.0) for x, y in points]
    m.text = str(kw.get("text", ""))
    return m


def test_round_trip_keeps_every_field() -> None:
    ups = [
        add_update(
            "box/2", vertices=SQUARE, velocity=(0.1, -0.2), stamp_ns=12_345_678_901, lifetime_s=1.5, label="b"
        ),
        add_update("person", disc=(1.0, -2.0, 0.25), velocity=(0.0, 0.4), stamp_ns=7),
        delete_update("old/4"),
        delete_all_update("sim"),
        delete_all_update(""),
    ]
    back, errors = obstacles_from_msg(obstacles_to_msg(ups))
    assert errors == []
    assert back == ups
    # a disc travels as a CYLINDER of that diameter and comes back as the polygon that contains it
    assert back[1].disc == (1.0, -2.0, 0.25)
    for x, y in back[1].vertices:
        assert math.hypot(x - 1.0, y + 2.0) >= 0.25


def test_clockwise_closed_strip_becomes_counter_clockwise_vertices() -> None:
    cw = [(0.0, 0.0), (0.0, 1.0), (1.0, 1.0), (1.0, 0.0), (0.0, 0.0)]  # closed, clockwise
    u = obstacle_from_marker(_strip(cw))
    assert u.action is ObstacleAction.ADD and u.name == "box/0"
    v = u.vertices
    area = 0.5 * sum(v[i - 1][0] * v[i][1] - v[i][0] * v[i - 1][1] for i in range(len(v)))
    assert len(v) == 4 and area == pytest.approx(1.0)


def test_marker_pose_moves_and_turns_the_points() -> None:
    m = _strip([(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)])
    m.pose.position.x, m.pose.position.y = 2.0, 3.0
    m.pose.orientation.z, m.pose.orientation.w = math.sin(math.pi / 4), math.cos(math.pi / 4)  # 90 deg
    u = obstacle_from_marker(m)
    got = sorted((round(x, 9), round(y, 9)) for x, y in u.vertices)
    assert got == [(1.0, 3.0), (2.0, 3.0), (2.0, 4.0)]


def test_text_carries_velocity_and_name() -> None:
    assert parse_text(format_text((0.3, -0.1), "person1")) == ((0.3, -0.1), "person1")
    assert parse_text("") == ((0.0, 0.0), "")
    u = obstacle_from_marker(_strip(SQUARE, text='{"velocity": [0.2, 0], "name": "cart"}'))
    assert u.velocity == (0.2, 0.0) and u.label == "cart" and u.moving


@pytest.mark.parametrize(
    ("points", "reason"),
    [
        ([(0.0, 0.0), (2.0, 0.0), (1.0, 0.3), (2.0, 2.0), (0.0, 2.0)], "not convex"),
        ([(0.0, 0.0), (1.0, 0.0), (math.nan, 1.0)], "finite"),
        ([(0.0, 0.0), (1.0, 0.0)], "at least 3"),
        ([(0.0, 0.0), (1.0, 0.0), (2.0, 0.0)], "area"),
        ([(0.0, 0.0), (1e4, 0.0), (0.0, 1.0)], "out"),
        ([(math.cos(0.8 * math.pi * k), math.sin(0.8 * math.pi * k)) for k in range(5)], "crosses itself"),
        (
            [(math.cos(2 * math.pi * k / 80), math.sin(2 * math.pi * k / 80)) for k in range(80)],
            f"more than {MAX_VERTICES}",
        ),
    ],
)
def test_bad_polygons_are_refused_with_the_reason(points: list[tuple[float, float]], reason: str) -> None:
    with pytest.raises(ObstacleError, match=reason):
        check_polygon(points, "box/0")
    # through the message: the marker is skipped with the same reason, its neighbours are kept
    arr = MarkerArray()
    arr.markers = [_strip(points, id=1), _strip(SQUARE, id=2)]
    ups, errors = obstacles_from_msg(arr)
    assert [u.name for u in ups] == ["box/2"]
    assert len(errors) == 1 and errors[0].name == "box/1" and reason in str(errors[0])


def test_collinear_middle_points_are_dropped() -> None:
    v = check_polygon([(0.0, 0.0), (0.5, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)])
    assert len(v) == 4


@pytest.mark.parametrize(
    ("tweak", "reason"),
    [
        (lambda m: setattr(m.header, "frame_id", "map"), "frame 'map'"),
        (lambda m: setattr(m, "text", '{"velocity": [9, 0]}'), "above"),
        (lambda m: setattr(m, "text", '{"speed": 1}'), "unknown text key"),
        (lambda m: setattr(m, "text", "fast"), "JSON"),
        (lambda m: setattr(m, "text", '{"velocity": [NaN, 0]}'), "JSON"),
        (lambda m: setattr(m, "type", Marker.SPHERE), "not an obstacle shape"),
        (lambda m: setattr(m, "action", 1), "unknown action"),
        (lambda m: setattr(m, "ns", ""), "ns is empty"),
        (lambda m: setattr(m.pose.orientation, "x", 0.5), "tilted"),
        (lambda m: setattr(m.pose.position, "x", math.inf), "NaN or infinite"),
    ],
)
def test_bad_markers_are_refused_with_the_reason(tweak: object, reason: str) -> None:
    m = _strip(SQUARE)
    tweak(m)  # type: ignore[operator]
    with pytest.raises(ObstacleError, match=reason):
        obstacle_from_marker(m)


def test_elliptic_cylinder_and_bad_radius_are_refused() -> None:
    m = Marker()
    m.header.frame_id = "world"
    m.ns, m.type, m.action = "p", Marker.CYLINDER, Marker.ADD
    m.pose.orientation.w = 1.0
    m.scale.x, m.scale.y = 0.5, 0.4
    with pytest.raises(ObstacleError, match="disc"):
        obstacle_from_marker(m)
    m.scale.x = m.scale.y = -0.5
    with pytest.raises(ObstacleError, match="radius"):
        obstacle_from_marker(m)


def test_too_many_markers_refuse_the_message() -> None:
    arr = MarkerArray()
    arr.markers = [_strip(SQUARE, id=k) for k in range(MAX_MARKERS + 1)]
    ups, errors = obstacles_from_msg(arr)
    assert ups == [] and len(errors) == 1 and "more than" in str(errors[0])


def test_names() -> None:
    assert split_name("box") == ("box", 0)
    assert split_name("tracker/12") == ("tracker", 12)
    for bad in ("", "/3", "box/x"):
        with pytest.raises(ObstacleError):
            split_name(bad)
    with pytest.raises(ObstacleError, match="lifetime"):
        add_update("box", vertices=SQUARE, lifetime_s=-1.0)
    with pytest.raises(ObstacleError, match="either"):
        add_update("box")
