"""The planner node's live world without ROS: obstacles from the topic merged with the file's, handed
to the planner once per change, expired, refused with reasons, and robots an obstacle arrived on."""

from __future__ import annotations

import json

import numpy as np
import pytest

from formation_msgs_py.obstacles import add_update, delete_all_update, delete_update
from formation_msgs_py.status import PlannerStatus
from formation_planner.ros.live_world import LiveWorld
from formation_planner.ros.settings import REPO_ROOT, PlannerNodeSettings
from formation_planner.ros.supervisor import Action, PoseSample, Supervisor
from formation_planner.scenario import load_scenario

SCEN = load_scenario(REPO_ROOT / "config" / "scenarios" / "seed_4.yaml")
GOAL = json.dumps({"slots": {r.id: list(r.goal) for r in SCEN.robots}, "id": "g1"})
NOW = 1_797_000_000.0
NS = int(NOW * 1e9)
BOX = [(0.0, -1.2), (0.4, -1.2), (0.4, -0.8), (0.0, -0.8)]


def sup() -> Supervisor:
    s = Supervisor(SCEN, PlannerNodeSettings(), "milp", 0.2, 16)
    for r in SCEN.robots:
        s.on_pose(r.id, PoseSample(*r.start, NOW, NOW))
    s.on_goal_text(GOAL, NOW)
    return s


def test_a_change_reaches_the_planner_once_and_from_the_next_tick() -> None:
    s = sup()
    first = s.tick(NOW + 0.1)
    assert first.world is not None and len(first.world) == len(SCEN.obstacles)  # the file's, at start
    assert s.tick(NOW + 0.2).world is None  # nothing changed: nothing to hand over
    s.on_obstacles([add_update("box", vertices=BOX, stamp_ns=NS)], [], NOW + 0.25)
    t = s.tick(NOW + 0.3)
    assert t.world is not None and len(t.world) == len(SCEN.obstacles) + 1
    assert t.world.names[-1] == "box/0"
    assert np.allclose(t.world.polygons[-1].vertices.min(axis=0), [0.0, -1.2])
    assert s.tick(NOW + 0.4).world is None
    st = PlannerStatus.from_json(s.status(NOW + 0.4).to_json())
    assert st.world["obstacles"] == len(SCEN.obstacles) + 1 and "box/0" in st.world["live"]
    s.on_obstacles([delete_update("box")], [], NOW + 0.45)
    t = s.tick(NOW + 0.5)
    assert t.world is not None and len(t.world) == len(SCEN.obstacles)


def test_a_moving_obstacle_is_extrapolated_from_its_stamp_and_a_refresh_is_no_change() -> None:
    w = LiveWorld(SCEN)
    w.apply([add_update("cart", vertices=BOX, velocity=(0.2, 0.0), stamp_ns=NS)], [], NOW + 0.05)
    rev = w.revision
    world = w.world(NOW + 1.0)
    cart = world.polygons[world.names.index("cart/0")]
    assert cart.vertices.min(axis=0) == pytest.approx([0.2, -1.2])  # 0.2 m/s for 1 s from its stamp
    assert world.velocities[world.names.index("cart/0")].tolist() == [0.2, 0.0]
    # the publisher re-sends it where it is now: the same world, no hand-over
    moved = [(x + 0.1, y) for x, y in BOX]
    w.apply(
        [add_update("cart", vertices=moved, velocity=(0.2, 0.0), stamp_ns=NS + 500_000_000)], [], NOW + 0.6
    )
    assert w.revision == rev
    # a real move (not where it was predicted) is a change
    w.apply([add_update("cart", vertices=BOX, velocity=(0.2, 0.0), stamp_ns=NS + 600_000_000)], [], NOW + 0.7)
    assert w.revision == rev + 1


def test_lifetime_deleteall_and_refusals() -> None:
    s = sup()
    s.tick(NOW)
    s.on_obstacles(
        [
            add_update("tracker/7", disc=(0.0, 1.0, 0.25), stamp_ns=NS, lifetime_s=0.5),
            add_update("tracker/8", disc=(1.0, 1.0, 0.25), stamp_ns=NS),
            add_update("box", vertices=BOX, stamp_ns=NS),
        ],
        [],
        NOW,
    )
    assert set(s.world.live) == {"tracker/7", "tracker/8", "box/0"}
    s.tick(NOW + 0.6)  # tracker/7's lifetime is over
    assert set(s.world.live) == {"tracker/8", "box/0"}
    s.on_obstacles([delete_all_update("tracker")], [], NOW + 0.7)
    assert set(s.world.live) == {"box/0"}
    # stamped far in the future (clocks apart): refused, with the reason in the status
    s.on_obstacles([add_update("late", vertices=BOX, stamp_ns=NS + 10_000_000_000)], [], NOW + 0.8)
    st = s.status(NOW + 0.8).to_dict()["world"]
    assert "late/0" not in st["live"] and st["rejected"] == 1
    assert st["last_rejection"]["name"] == "late/0" and "future" in st["last_rejection"]["reason"]
    s.on_obstacles([delete_all_update("")], [], NOW + 0.9)
    assert s.world.live == {}
    assert len(s.world.world(NOW + 1.0)) == len(SCEN.obstacles)  # never the file's


def test_an_obstacle_put_on_a_robot_is_reported() -> None:
    s = sup()
    s.tick(NOW)
    x, y, _ = SCEN.robots[1].start
    s.on_obstacles(
        [add_update("box", vertices=[(x - 0.1, y - 0.1), (x + 0.1, y - 0.1), (x, y + 0.1)], stamp_ns=NS)],
        [],
        NOW,
    )
    t = s.tick(NOW + 0.1)
    assert t.action is Action.PLAN and t.world is not None
    assert s.overlapping == {SCEN.robots[1].id: "box/0"}
    assert f"{SCEN.robots[1].id} overlaps obstacle box/0" in t.reason
    st = PlannerStatus.from_json(s.status(NOW + 0.1).to_json())
    assert st.world["overlapping"] == {SCEN.robots[1].id: "box/0"}
    s.on_obstacles([delete_update("box")], [], NOW + 0.2)
    s.tick(NOW + 0.3)
    assert s.overlapping == {}


def test_the_files_moving_and_appearing_obstacles_are_not_static_ones() -> None:
    scen = load_scenario(REPO_ROOT / "config" / "scenarios" / "dynamic" / "appearing_box.yaml")
    w = LiveWorld(scen)
    assert len(w.world(NOW)) == 0 and w.skipped_from_file == 1
