"""Obstacles that change at run time, over real ROS 2 (the planner node in-process, isolated DDS):
an obstacle added on ``/formation/obstacles`` is avoided from the next replan, a removed one frees the
path, one put on top of a robot is reported and the robot never plans to go deeper; ``formation-obstacle``
sends them and reports the planner's answer.

The robot's pose is held fixed (nothing drives it), so every plan starts at the same place and
differs only by what the planner was told. Plans are judged here from their poses against the box
(exact segment-to-polygon distances computed in this file), never from the planner's own figures.
"""

from __future__ import annotations

import itertools
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from formation_msgs_py import names
from formation_msgs_py.convert import obstacles_to_msg, path_to_arrays, stamp_to_ns
from formation_msgs_py.obstacles import add_update, delete_update
from formation_msgs_py.status import PlannerStatus

from .conftest import Probe, ros_env, script, wait_until
from .test_planner_node import PoseFeed

pytestmark = pytest.mark.ros

from nav_msgs.msg import Path as PathMsg  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

START = (-1.0, 0.0, 0.0)
GOAL = (2.0, 0.0)
RADIUS = 0.08
#: Across the straight way from START to GOAL, within one plan's reach (0.3 m/s for 2.8 s).
BOX = [(-0.55, -0.3), (-0.25, -0.3), (-0.25, 0.3), (-0.55, 0.3)]


def _scenario(tmp_path: Path) -> Path:
    p = tmp_path / "one_robot.yaml"
    p.write_text(
        "name: one_robot\narena: {x: [-3.0, 3.0], y: [-1.5, 1.5]}\nrobots:\n"
        f"  - {{id: jetbot1, radius: {RADIUS}, start: {list(START)}, goal: {list(GOAL)}}}\n"
        "obstacles: []\nformation: {leader: jetbot1}\nlimits: {v_max: 0.3, omega_max: 2.0}\nd_min: 0.2\n"
    )
    return p


def _point_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = float(np.clip(np.dot(p - a, ab) / max(float(np.dot(ab, ab)), 1e-18), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * ab)))


def _inside(p: np.ndarray, poly: np.ndarray) -> bool:
    """Point in a counter-clockwise convex polygon."""
    e = np.roll(poly, -1, axis=0) - poly
    return bool(np.all(e[:, 0] * (p[1] - poly[:, 1]) - e[:, 1] * (p[0] - poly[:, 0]) >= 0))


def _cross(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> bool:
    def o(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> float:
        return float((q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]))

    return o(a, b, c) * o(a, b, d) < 0 and o(c, d, a) * o(c, d, b) < 0


def path_clearance(states: np.ndarray, poly_pts: list[tuple[float, float]]) -> float:
    """Smallest distance from the straight segments of a path to a convex polygon (negative: a
    sample inside, by its depth; a segment crossing it counts as 0)."""
    poly = np.array(poly_pts, dtype=float)
    edges = list(zip(poly, np.roll(poly, -1, axis=0), strict=True))
    best = np.inf
    xy = states[:, :2]
    for p in xy:
        d = min(_point_segment(p, a, b) for a, b in edges)
        best = min(best, -d if _inside(p, poly) else d)
    for a, b in itertools.pairwise(xy):
        if any(_cross(a, b, c, d) for c, d in edges):
            best = min(best, 0.0)
        best = min(best, min(_point_segment(v, a, b) for v in poly))
    return float(best)


def _statuses(msgs: list) -> list[PlannerStatus]:
    return [PlannerStatus.from_json(m.data) for _, m in list(msgs)]


def test_obstacles_added_moved_and_removed_at_run_time(probe: Probe, tmp_path: Path) -> None:
    from rclpy.parameter import Parameter

    from formation_planner.ros.obstacle_cli import ObstacleSender
    from formation_planner.ros.planner_node import PlannerNode

    scen = _scenario(tmp_path)
    status = probe.collect(String, names.STATUS_TOPIC, names.STATUS_QOS)
    plans = probe.collect(PathMsg, names.plan_topic("jetbot1"), names.PLAN_QOS)
    world_msgs = probe.collect(String, names.WORLD_TOPIC, names.WORLD_QOS)
    node = PlannerNode(
        context=probe.ctx,
        parameter_overrides=[
            Parameter("scenario_file", value=str(scen)),
            Parameter("use_scenario_goals", value=True),
            Parameter("uncontrolled.enabled", value=False),  # the pose is held fixed on purpose
        ],
    )
    probe.add(node)
    feed = PoseFeed(probe, {"jetbot1": START})
    sender = ObstacleSender(probe.node)
    try:

        def plans_since(t: float) -> list[np.ndarray]:
            return [path_to_arrays(m)[1] for at, m in list(plans) if at > t]

        def solver_plans_since(t: float) -> int:
            return sum(1 for s in _statuses(status) if s.replan and s.replan["t0"] > t)

        # no obstacle: the solver's plan drives straight through where the box will be
        wait_until(
            lambda: any(s.replan and s.replan["status"] == "optimal" for s in _statuses(status)),
            60.0,
            "a solver plan",
        )
        time.sleep(0.3)
        straight = plans_since(0.0)[-1]
        assert path_clearance(straight, BOX) < RADIUS  # the box would be in the way
        # the box on the topic (through the CLI's sender, which waits for the planner's word)
        wait_until(lambda: sender.status is not None, 10.0, "a status")
        before = sender.status
        assert before is not None
        t_add = time.monotonic()
        ok, msg = sender.send(
            add_update("box", vertices=BOX, stamp_ns=int(probe.node.get_clock().now().nanoseconds)),
            before,
            10.0,
        )
        assert ok, msg
        seen_at = time.monotonic()
        # every plan published once the planner had it (after the replan then running) keeps clear
        wait_until(lambda: len(plans_since(seen_at)) >= 6, 20.0, "plans after the box")
        after = plans_since(seen_at)[1:]
        for st in after:
            assert path_clearance(st, BOX) >= RADIUS - 1e-3
        assert max(abs(st[:, 1]).max() for st in after) > 0.2  # it goes round, not just stops short
        # the drivers' safety filters got it too
        worlds = [m.data for at, m in list(world_msgs) if at > t_add]
        assert any('"box/0"' in w for w in worlds)
        # removed: the way is free again (some plan passes where the box was)
        before = sender.status
        assert before is not None
        ok, msg = sender.send(delete_update("box"), before, 10.0)
        assert ok, msg
        gone_at = time.monotonic()
        wait_until(
            lambda: any(path_clearance(st, BOX) < RADIUS for st in plans_since(gone_at)),
            20.0,
            "a straight plan",
        )
        assert solver_plans_since(0.0) > 0
        # dropped on top of the robot: reported, and no plan goes deeper than the robot is now
        x, y = START[0], START[1]
        on_top = [(x - 0.15, y - 0.05), (x + 0.05, y - 0.05), (x + 0.05, y + 0.15), (x - 0.15, y + 0.15)]
        before = sender.status
        assert before is not None
        ok, msg = sender.send(
            add_update("crate", vertices=on_top, stamp_ns=int(probe.node.get_clock().now().nanoseconds)),
            before,
            10.0,
        )
        assert ok, msg
        st = wait_until(
            lambda: next((s for s in _statuses(status)[-3:] if s.world.get("overlapping")), None),
            5.0,
            "overlapping in the status",
        )
        assert st.world["overlapping"] == {"jetbot1": "crate/0"}
        assert "jetbot1 overlaps obstacle crate/0" in st.reason
        dropped_at = time.monotonic()
        wait_until(lambda: len(plans_since(dropped_at)) >= 5, 20.0, "plans with the crate")
        depth0 = path_clearance(np.array([[x, y, 0.0]]), on_top)  # the robot's centre is inside: < 0
        assert depth0 < 0
        for st_ in plans_since(dropped_at)[1:]:
            d = [path_clearance(st_[k : k + 1], on_top) for k in range(len(st_))]
            assert min(d) >= depth0 - 1e-3, "a plan drives deeper into the obstacle"
        # messages the planner refuses: the reason, naming the obstacle, in the status
        bad = probe.publisher(MarkerArray, names.OBSTACLES_TOPIC, names.OBSTACLES_QOS)
        wait_until(lambda: bad.get_subscription_count() > 0, 5.0, "the planner's obstacle subscription")
        msg_ = obstacles_to_msg([add_update("bent", vertices=BOX)])
        msg_.markers[0].points[1].x = -0.45  # a dent: no longer convex
        msg_.markers[0].points[1].y = 0.0
        bad.publish(msg_)
        st = wait_until(
            lambda: next(
                (
                    s
                    for s in _statuses(status)[-3:]
                    if (s.world.get("last_rejection") or {}).get("name") == "bent/0"
                ),
                None,
            ),
            5.0,
            "the refusal",
        )
        assert "not convex" in st.world["last_rejection"]["reason"]
        assert "bent/0" not in st.world["live"]
        # the command-line tool, against the same planner: moving crate away, then removing it
        env = ros_env()
        out = subprocess.run(
            [script("formation-obstacle"), "move", "crate", "--box", "1.0", "1.0", "0.2", "0.2"],
            env=env,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert out.returncode == 0, out.stdout + out.stderr
        assert "done" in out.stdout
        wait_until(lambda: not _statuses(status)[-1].world.get("overlapping"), 5.0, "crate moved away")
        out = subprocess.run(
            [script("formation-obstacle"), "remove", "nothere"],
            env=env,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert out.returncode == 1 and "no live obstacle nothere/0" in out.stderr
        out = subprocess.run(
            [script("formation-obstacle"), "remove", "--all"],
            env=env,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert out.returncode == 0, out.stdout + out.stderr
        wait_until(lambda: _statuses(status)[-1].world.get("live") == {}, 5.0, "no live obstacle")
        assert stamp_to_ns  # (imported for symmetry with the planner node tests)
    finally:
        feed.close()
        node.on_shutdown()


@pytest.mark.parametrize(
    ("args", "reason"),
    [
        (["add", "box", "--vertices", "0", "0", "1", "0", "1"], "x y pairs"),
        (["add", "box", "--vertices", "0", "0", "2", "0", "1", "0.2", "2", "2", "0", "2"], "not convex"),
        (["add", "box", "--disc", "0", "0", "-1"], "radius"),
        (["add", "box", "--box", "0", "0", "1", "1", "--velocity", "9", "0"], "above"),
        (["add", "b@x", "--box", "0", "0", "1", "1"], "namespace"),
        (["add", "box", "--box", "0", "0", "0", "1"], "width and height"),
        (["add", "box", "--box", "0", "0", "1", "1", "--lifetime", "-1"], "lifetime"),
    ],
)
def test_bad_obstacles_are_refused_before_any_ros_work(args: list[str], reason: str) -> None:
    out = subprocess.run(
        [script("formation-obstacle"), *args], env=ros_env(), capture_output=True, text=True, timeout=30
    )
    assert out.returncode == 2
    assert out.stderr.startswith("formation-obstacle: error:") and reason in out.stderr
    assert "Traceback" not in out.stderr
