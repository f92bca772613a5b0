"""The pure scene model: markers read and applied as RViz does, the world assembled, the entities."""

from __future__ import annotations

import math
from types import SimpleNamespace as NS

import numpy as np
import pytest

from formation_planner.scene import (
    ADD,
    DELETE,
    DELETEALL,
    MarkerAction,
    MarkerStore,
    WorldModel,
    entity_deletions,
    marker_actions_from_msg,
    scene_entities,
)

MARKERS = "/formation/markers"
OBST = "/formation/obstacles"


def _marker(
    ns: str,
    mid: int,
    typ: int = 4,
    action: int = 0,
    points=(),
    pos=(0.0, 0.0),
    yaw=0.0,
    scale=(0.02, 0, 0),
    text: str = "",
    frame: str = "world",
    lifetime_s: int = 0,
):
    return NS(
        header=NS(frame_id=frame),
        ns=ns,
        id=mid,
        type=typ,
        action=action,
        pose=NS(
            position=NS(x=pos[0], y=pos[1], z=0.0),
            orientation=NS(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)),
        ),
        points=[NS(x=x, y=y, z=0.0) for x, y in points],
        scale=NS(x=scale[0], y=scale[1], z=scale[2]),
        color=NS(r=1.0, g=0.0, b=0.0, a=1.0),
        text=text,
        lifetime=NS(sec=lifetime_s, nanosec=0),
    )


def test_marker_pose_is_applied_to_its_points():
    # a unit square in the marker's frame, the marker at (1, 2) turned by 90 degrees
    m = _marker("box", 3, points=[(0, 0), (1, 0), (1, 1), (0, 1)], pos=(1.0, 2.0), yaw=math.pi / 2)
    (a,) = marker_actions_from_msg(NS(markers=[m]))
    assert (a.action, a.ns, a.marker_id, a.kind) == (ADD, "box", 3, "line_strip")
    assert np.allclose(a.points, [(1, 2), (1, 3), (0, 3), (0, 2)], atol=1e-12)


def test_marker_with_nan_is_dropped_and_actions_are_read():
    bad = _marker("x", 1, points=[(math.nan, 0), (1, 0)])
    out = marker_actions_from_msg(NS(markers=[bad, _marker("x", 2, action=2), _marker("", 0, action=3)]))
    assert [(a.action, a.marker_id) for a in out] == [(DELETE, 2), (DELETEALL, 0)]


def test_store_add_replace_delete_deleteall_and_lifetime():
    s = MarkerStore()
    s.apply([MarkerAction(ADD, "a", 1, points=((0, 0),)), MarkerAction(ADD, "b", 1)], 0.0)
    s.apply([MarkerAction(ADD, "a", 1, points=((5, 5),))], 0.1)  # replaces
    assert [(a.ns, a.points) for a in s.active(0.2)] == [("a", ((5, 5),)), ("b", ())]
    s.apply([MarkerAction(DELETE, "b", 1)], 0.3)
    assert [a.ns for a in s.active(0.3)] == ["a"]
    s.apply([MarkerAction(DELETEALL, "", 0), MarkerAction(ADD, "c", 0, lifetime_s=0.5)], 1.0)
    assert [a.ns for a in s.active(1.4)] == ["c"]
    assert s.active(1.6) == []  # expired


ARENA = [(-3.5, -1.5), (3.5, -1.5), (3.5, 1.5), (-3.5, 1.5), (-3.5, -1.5)]


def _planner_markers():
    return [
        _marker("", 0, action=3),
        _marker("arena", 0, points=ARENA),
        _marker("obstacles", 0, points=[(0, 0), (1, 0), (1, 1), (0, 0)]),
        _marker("plans", 0, points=[(9, 9), (9, 8)]),
        _marker("goals", 1, typ=3, pos=(2.0, 0.5), scale=(0.24, 0.24, 0.01)),
        _marker("labels", 1, typ=9, pos=(2.0, 0.5), text="jetbot2"),
        _marker("debug", 7, typ=2, pos=(0.1, 0.2), scale=(0.1, 0.1, 0.1)),
        _marker("arena", 9, points=ARENA, frame="map"),
    ]


def test_world_from_planner_markers_poses_plans_and_status():
    w = WorldModel(["jetbot1"], pose_timeout_s=0.5, robot_radius_m=0.1)
    w.add_marker_topic(MARKERS)
    w.on_markers(MARKERS, marker_actions_from_msg(NS(markers=_planner_markers())), 10.0)
    new = w.on_status({"state": "planning", "reason": "ok", "robots": ["jetbot1", "jetbot2"]}, 10.0)
    assert new == ["jetbot2"]
    w.on_pose("jetbot1", 1.0, 0.5, 0.3, 10.0)
    w.on_pose("jetbot2", -1.0, 0.0, 0.0, 9.0)
    w.on_plan("jetbot2", [(-1.0, 0.0), (0.0, 0.2), (2.0, 0.5)], 9.9)
    st = w.snapshot(10.2)
    assert st.arena == tuple(ARENA[:-1])
    assert [o.vertices for o in st.obstacles] == [((0, 0), (1, 0), (1, 1))]  # the closing point dropped
    assert [(g.robot_id, g.index, g.x, g.y, g.radius_m) for g in st.goals] == [("jetbot2", 1, 2.0, 0.5, 0.12)]
    assert [(p.robot_id, p.points[-1]) for p in st.plans] == [("jetbot2", (2.0, 0.5))]  # "plans" ns ignored
    r1, r2 = st.robots
    assert (r1.robot_id, r1.x, r1.y, r1.stale, r1.radius_m) == ("jetbot1", 1.0, 0.5, False, 0.1)
    assert (r2.robot_id, r2.stale, r2.radius_m) == ("jetbot2", True, 0.12)  # 1.2 s old; radius from its goal
    assert r2.age_s == pytest.approx(1.2)
    assert [a.ns for a in st.extra] == ["debug"]
    assert st.ignored == 1  # the marker in frame "map"
    assert st.status_age_s == pytest.approx(0.2)


def test_obstacle_topic_every_shape_is_an_obstacle_and_moves_with_its_updates():
    w = WorldModel()
    w.add_marker_topic(OBST, obstacles_only=True)
    person = _marker("person", 4, typ=3, pos=(1.0, -1.0), scale=(0.5, 0.5, 1.7))
    box = _marker("box", 1, typ=1, pos=(0.0, 0.0), yaw=math.pi / 2, scale=(2.0, 1.0, 0.3))
    w.on_markers(OBST, marker_actions_from_msg(NS(markers=[person, box])), 0.0)
    st = w.snapshot(0.0)
    disc = next(o for o in st.obstacles if o.is_disc)
    assert (disc.centre, disc.radius_m, disc.source) == ((1.0, -1.0), 0.25, f"{OBST}:person/4")
    cube = next(o for o in st.obstacles if not o.is_disc)
    assert np.allclose(sorted(cube.vertices), sorted([(0.5, -1.0), (0.5, 1.0), (-0.5, 1.0), (-0.5, -1.0)]))
    moved = _marker("person", 4, typ=3, pos=(1.3, -1.0), scale=(0.5, 0.5, 1.7))
    w.on_markers(OBST, marker_actions_from_msg(NS(markers=[moved])), 0.1)
    assert next(o for o in w.snapshot(0.1).obstacles if o.is_disc).centre == (1.3, -1.0)
    w.on_markers(OBST, marker_actions_from_msg(NS(markers=[_marker("person", 4, action=2)])), 0.2)
    assert [o.is_disc for o in w.snapshot(0.2).obstacles] == [False]


def test_scene_entities_name_place_and_stamp_everything():
    w = WorldModel(["jetbot1", "jetbot2"], pose_timeout_s=0.5)
    w.add_marker_topic(MARKERS)
    w.on_markers(MARKERS, marker_actions_from_msg(NS(markers=_planner_markers())), 10.0)
    w.on_pose("jetbot1", 1.0, 0.5, 0.3, 9.95)
    w.on_pose("jetbot2", -1.0, 0.0, 0.0, 9.0)
    w.on_plan("jetbot1", [(1.0, 0.5), (2.0, 0.5)], 9.9)
    w.on_status(
        {"state": "planning", "reason": "replanning", "replan": {"solve_ms": 23.4, "status": "optimal"}}, 10.0
    )
    ents = {e.entity_id: e for e in scene_entities(w.snapshot(10.0))}
    assert set(ents) == {
        "arena",
        f"obstacle/{MARKERS}:obstacles/0",
        "goal/jetbot2",
        "plan/jetbot1",
        "robot/jetbot1",
        "robot/jetbot2",
        "marker/debug/7",
        "status",
    }
    r1 = ents["robot/jetbot1"]
    assert r1.cylinders[0].centre[:2] == (1.0, 0.5)
    assert r1.arrows[0].yaw_rad == 0.3
    assert r1.stamp_ns == round(9.95e9)  # the pose's stamp, not the update's
    assert r1.texts[0].text == "jetbot1"
    assert ents["robot/jetbot2"].texts[0].text == "jetbot2 (pose 1.0 s old)"
    assert ents["arena"].lines[0].kind == "loop" and len(ents["arena"].lines[0].points) == 4
    assert ents["status"].texts[0].text == "planning: replanning; solve 23 ms (optimal)"
    assert ents["plan/jetbot1"].stamp_ns == round(9.9e9)
    # a robot whose plan is emptied loses its plan entity; the diff says which ids to delete
    w.on_plan("jetbot1", [], 10.1)
    later = scene_entities(w.snapshot(10.1))
    assert entity_deletions(ents, later) == ["plan/jetbot1"]
