"""Goal messages in the planner, without ROS: the supervisor's goal path under hostile and flooding input.

The supervisor (``formation_planner.ros.supervisor``) gets random JSON, random bytes and near-valid goals
against the seed's lab; it must answer each with acceptance or a reason, keep the goal in force on a
rejection, and count every message (received = used + rejected + dropped). Accepted goals are judged
independently: the slots are recomputed against the arena, the obstacles (inflated by the robot radius)
and ``d_min`` with geometry written here. The newest-wins inbox is checked with real threads, and the goal
path is checked to import nothing (the first ``shape`` goal used to import ``scipy.optimize`` while it
held the node's lock; the assignment no longer uses scipy at all).
"""

from __future__ import annotations

import contextlib
import json
import math
import struct
import subprocess
import sys
import threading

import numpy as np
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from hypothesis.errors import InvalidArgument

from formation_msgs_py.goal import SHAPES, GoalError
from formation_msgs_py.status import PlannerStatus
from formation_planner.ros.goals import GoalInbox, check_goal_message
from formation_planner.ros.settings import REPO_ROOT, PlannerNodeSettings
from formation_planner.ros.supervisor import PoseSample, Supervisor, check_goal
from formation_planner.scenario import load_scenario

SCEN = load_scenario(REPO_ROOT / "config" / "scenarios" / "seed_4.yaml")
NOW = 1_797_000_000.0
FUZZ = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def supervisor(goal_in_force: bool = True) -> Supervisor:
    s = Supervisor(SCEN, PlannerNodeSettings(use_scenario_goals=goal_in_force), "milp", 0.2, 16)
    for r in SCEN.robots:
        s.on_pose(r.id, PoseSample(r.start[0], r.start[1], r.start[2], NOW, NOW))
    return s


def cdr(text: bytes) -> bytes:
    return b"\x00\x01\x00\x00" + struct.pack("<I", len(text) + 1) + text + b"\x00"


def inside_convex(p: tuple[float, float], verts: np.ndarray, margin: float) -> bool:
    """``p`` closer than ``margin`` to the convex polygon ``verts`` (or inside it): independent geometry."""
    n = len(verts)
    signs = []
    for i in range(n):
        a, b = verts[i], verts[(i + 1) % n]
        signs.append((b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]))
    if all(s >= 0 for s in signs) or all(s <= 0 for s in signs):
        return True

    def seg_dist(a: np.ndarray, b: np.ndarray) -> float:
        ab, ap = b - a, np.asarray(p) - a
        t = min(1.0, max(0.0, float(ap @ ab) / float(ab @ ab)))
        return float(np.hypot(*(ap - t * ab)))

    return min(seg_dist(verts[i], verts[(i + 1) % n]) for i in range(n)) < margin


def assert_goals_valid(goals: dict[str, list[float]]) -> None:
    a = SCEN.arena
    radius = {r.id: r.radius for r in SCEN.robots}
    for rid, (x, y) in goals.items():
        r = radius[rid]
        assert a.x_min + r - 1e-9 <= x <= a.x_max - r + 1e-9 and a.y_min + r - 1e-9 <= y <= a.y_max - r + 1e-9
        for o in SCEN.obstacles:
            assert not inside_convex((x, y), np.asarray(o.vertices), r - 1e-9), (rid, x, y)
    ids = list(goals)
    for i in range(len(ids)):
        for j in range(i + 1, len(ids)):
            gi, gj = goals[ids[i]], goals[ids[j]]
            assert math.hypot(gi[0] - gj[0], gi[1] - gj[1]) >= SCEN.d_min - 1e-9


a = SCEN.arena
in_x = st.floats(min_value=a.x_min - 0.5, max_value=a.x_max + 0.5, allow_nan=False)
in_y = st.floats(min_value=a.y_min - 0.5, max_value=a.y_max + 0.5, allow_nan=False)
robot = st.sampled_from([*SCEN.ids, "robot_7"])
junk = st.recursive(
    st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=8),
    lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=6), c, max_size=4),
    max_leaves=20,
)
#: Goals that the seed's lab can often take (in or near the arena), some with junk in them.
lab_goal = st.one_of(
    st.fixed_dictionaries(
        {"shape": st.sampled_from(SHAPES), "centre": st.tuples(in_x, in_y).map(list)},
        optional={
            "heading": st.floats(-10, 10),
            "spacing": st.floats(0.05, 3.0) | st.floats(1e3, 1e300) | junk,
            "leader": robot,
            "id": st.text(max_size=8),
        },
    ),
    st.fixed_dictionaries(
        {"slots": st.dictionaries(robot, st.tuples(in_x, in_y).map(list), min_size=1, max_size=4)},
        optional={"leader": robot | junk, "id": st.integers(-5, 5)},
    ),
    st.dictionaries(st.text(max_size=8), junk, max_size=4),
)


def note(what: str) -> None:
    """A hypothesis event (for the statistics) when inside a hypothesis test."""
    with contextlib.suppress(InvalidArgument):
        event(what)


def answer(s: Supervisor, message: bytes | str) -> tuple[bool, str]:
    before = s.goal_info
    ok, why = s.on_goal_text(message, NOW + 0.1)  # must not raise, whatever the message
    st_ = PlannerStatus.from_json(s.status(NOW + 0.1).to_json())
    assert st_.goals_received == st_.goals_used + st_.goals_rejected + st_.goals_dropped
    if ok:
        note(f"accepted {json.loads(s.goal.request.to_json()).get('shape', 'slots')}")  # type: ignore[union-attr]
        assert st_.goal is not None and st_.goal["seq"] == st_.goals_received
        assert_goals_valid({k: list(v) for k, v in st_.goal["goals"].items()})
    else:
        note(f"rejected: {' '.join(why.split(' ')[:2])}")
        assert why and st_.last_rejection is not None and st_.last_rejection["reason"] == why
        assert s.goal_info == before, "a rejected goal changed the goal in force"
    return ok, why


@FUZZ
@given(st.lists(lab_goal, min_size=1, max_size=4))
def test_lab_goals_are_taken_when_they_fit_and_rejected_with_a_reason_otherwise(goals):
    s = supervisor()
    for g in goals:
        answer(s, json.dumps(g))
    assert s.goals_received == len(goals) and s.goals_dropped == 0
    assert s.goals_used + s.goals_rejected == len(goals)


@FUZZ
@given(st.binary(max_size=200))
def test_random_bytes_as_a_message_are_a_reason(data):
    s = supervisor()
    for message in (data, cdr(data), data.decode("latin-1")):
        answer(s, message)


def test_the_named_hostile_goals_and_odd_values_are_reasons():
    s = supervisor()
    cases = {
        "[" * 1000: "levels deep",
        '{"slots": {"jetbot1": [' + "9" * 5000 + ", 0]}}": "characters long",
        '{"shape": "line", "centre": [0, 0], "spacing": 1e300}': "larger than the arena",
        '{"shape": "line", "centre": [0, 0], "heading": 1e300}': "",  # a heading is an angle: any works
        '{"shape": "line", "centre": [0, 0], "shape": "V"}': "duplicate key",
        '{"shape": "line", "centre": [0, 0], "id": "\\udbff"}': "lone surrogate",
    }
    for text, reason in cases.items():
        ok, why = answer(s, text)
        if reason:
            assert not ok and reason in why, (text[:40], why)
    assert cdr(b'{"shape"') and not answer(s, cdr(b"\xc3\x28"))[0]


def test_absurd_measured_poses_give_a_reason_not_an_exception():
    """Poses far out (finite, so the supervisor keeps them) make the slot assignment's costs overflow."""
    s = Supervisor(SCEN, PlannerNodeSettings(), "milp", 0.2, 16)
    for r in SCEN.robots:
        s.on_pose(r.id, PoseSample(1e200, -1e200, 0.0, NOW, NOW))
    ok, why = s.on_goal_text('{"shape": "triangle", "centre": [-2.7, 0.2], "heading": 3.14}', NOW)
    assert not ok and "far outside the arena" in why


def test_check_goal_message_raises_only_goal_errors_with_the_cause_kept():
    class Broken(bytes):
        def __bytes__(self) -> bytes:
            raise RuntimeError("boom")

    try:
        check_goal_message(SCEN, Broken(b"x"))
    except GoalError as ex:
        assert "RuntimeError: boom" in str(ex) and isinstance(ex.__cause__, RuntimeError)
    else:
        raise AssertionError("no GoalError")


def test_a_goal_taken_into_force_meanwhile_makes_the_hand_over_check_again():
    s = supervisor()
    slots = {"slots": {r.id: list(r.goal) for r in SCEN.robots}}
    s.inbox.put(json.dumps({**slots, "id": "late"}), NOW)
    entry = s.inbox.take()
    assert entry is not None
    check = check_goal(entry, s.goal_context())
    assert s.on_goal_text(json.dumps({**slots, "id": "first"}), NOW)[0]  # taken into force meanwhile
    assert s.hand_over(check, NOW) is None  # stale context: check again
    ok, _ = s.hand_over(check_goal(entry, s.goal_context()), NOW)  # type: ignore[misc]
    assert ok and s.goal_info is not None and s.goal_info["id"] == "late"


def test_newest_wins_and_every_message_is_counted():
    box = GoalInbox()
    for k in range(5):
        box.put(f"g{k}", NOW + k)
    e = box.take()
    assert e is not None and (e.seq, e.message, e.dropped) == (5, "g4", 4)
    assert box.take() is None and box.take(timeout=0.01) is None
    s = supervisor()
    good = [json.dumps({"slots": {"jetbot1": [-2.5 + 0.01 * k, 0.41]}, "id": f"f{k}"}) for k in range(20)]
    s.on_goal_text(json.dumps({"slots": {r.id: list(r.goal) for r in SCEN.robots}}), NOW)
    for g in good[:-1]:
        s.inbox.put(g, NOW)  # arrive while nothing is checked: all but the newest are dropped
    assert s.on_goal_text(good[-1], NOW)[0]
    st_ = s.status(NOW)
    assert (st_.goals_received, st_.goals_used, st_.goals_dropped, st_.goals_rejected) == (21, 2, 19, 0)
    assert st_.goal is not None and st_.goal["id"] == "f19"


def test_a_flood_from_another_thread_loses_nothing_silently():
    box = GoalInbox()
    n = 20000
    taken: list[int] = []
    done = threading.Event()

    def consume() -> None:
        while not (done.is_set() and box.take() is None):
            e = box.take(timeout=0.01)
            if e is not None:
                assert not taken or e.seq > taken[-1]
                taken.append(e.seq)
                last_dropped[0] = e.dropped

    last_dropped = [0]
    t = threading.Thread(target=consume)
    t.start()
    for k in range(n):
        box.put(f"g{k}", float(k))
    done.set()
    t.join(timeout=10)
    assert not t.is_alive()
    assert taken[-1] == n, "the newest message was not taken"
    assert box.arrived == n and len(taken) + box.dropped == n and last_dropped[0] == box.dropped


def test_the_goal_path_imports_nothing_once_the_node_module_is_loaded():
    """The first shape goal must not import a module (scipy.optimize took 0.6-1.7 s under the lock),
    and the planner's process does not load scipy.optimize at all (the slot assignment is numpy's)."""
    code = (
        "import sys, json\n"
        "import formation_planner.ros.planner_node\n"  # all the node imports (rclpy, the planners)
        "from formation_planner.ros.settings import REPO_ROOT, PlannerNodeSettings\n"
        "from formation_planner.ros.supervisor import PoseSample, Supervisor\n"
        "from formation_planner.scenario import load_scenario\n"
        "scen = load_scenario(REPO_ROOT / 'config' / 'scenarios' / 'seed_4.yaml')\n"
        "s = Supervisor(scen, PlannerNodeSettings(), 'milp', 0.2, 16)\n"
        "for r in scen.robots: s.on_pose(r.id, PoseSample(*r.start, 1.0, 1.0))\n"
        "before = set(sys.modules)\n"
        "ok, why = s.on_goal_text(json.dumps({'shape': 'triangle', 'centre': [-2.7, 0.2]}), 1.0)\n"
        'ok2, _ = s.on_goal_text(\'{"slots": {"jetbot1": [-2.4, 0.41]}, "leader": "jetbot2"}\', 1.0)\n'
        "bad, _ = s.on_goal_text('[' * 1000, 1.0)\n"
        "assert ok and ok2 and not bad, why\n"
        "new = sorted(set(sys.modules) - before)\n"
        "assert not new, new\n"
        "assert 'scipy.optimize' not in sys.modules\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
