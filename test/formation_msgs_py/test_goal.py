"""The goal wire form (formation_msgs_py.goal): parsing, rejection reasons, round trips."""

from __future__ import annotations

import json

import pytest

from formation_msgs_py.goal import SHAPES, GoalError, GoalRequest, parse_goal, slots_goal
from formation_planner.shapes import FormationShape


def test_shape_names_match_the_planner():
    assert set(SHAPES) == {s.value for s in FormationShape}


def test_the_documented_shape_command_parses():
    g = parse_goal('{"shape": "triangle", "centre": [-2.7, 0.2], "heading": 3.14, "spacing": 0.55}')
    assert (g.kind, g.shape, g.centre, g.heading, g.spacing) == ("shape", "triangle", (-2.7, 0.2), 3.14, 0.55)


def test_explicit_slots_leader_and_id():
    g = parse_goal(
        '{"slots": {"jetbot1": [-2.5, 0.41], "jetbot2": [-2.5, -0.14]}, "leader": "jetbot2", "id": 7}'
    )
    assert g.kind == "slots" and dict(g.slots) == {"jetbot1": (-2.5, 0.41), "jetbot2": (-2.5, -0.14)}
    assert g.leader == "jetbot2" and g.goal_id == "7"


def test_defaults_and_center_spelling():
    g = parse_goal('{"shape": "v", "center": [0, 0]}')
    assert g.shape == "V" and g.heading is None and g.spacing == 0.55


@pytest.mark.parametrize(
    "req",
    [
        GoalRequest(shape="line", centre=(1.0, -0.5), heading=0.3, spacing=0.4, leader="a", goal_id="x"),
        GoalRequest(slots={"a": (1.0, 2.0), "b": (-1.0, 0.5)}),
    ],
)
def test_round_trip(req):
    back = parse_goal(req.to_json())
    assert back.to_dict() == req.to_dict()


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("{not json", "not valid JSON"),
        ("", "empty"),
        ("[1, 2]", "must be a JSON object"),
        ('{"shape": "triangle", "centre": [NaN, 0]}', "NaN is not a number"),
        ('{"shape": "triangle", "centre": [1e999, 0]}', "must be finite"),
        ('{"shape": "hexagon", "centre": [0, 0]}', "unknown shape 'hexagon'"),
        ('{"shape": "line"}', "needs 'centre'"),
        ('{"shape": "line", "centre": [0]}', "centre must be [x, y]"),
        ('{"shape": "line", "centre": [0, "a"]}', "centre[1] must be a number"),
        ('{"shape": "line", "centre": [0, 0], "spacing": -1}', "spacing must be > 0"),
        ('{"shape": "line", "centre": [0, 0], "slots": {"a": [0, 0]}}', "exactly one of"),
        ('{"centre": [0, 0]}', "exactly one of"),
        ('{"slots": {}}', "non-empty"),
        ('{"slots": {"a": [0, 0]}, "spacing": 1}', "belongs to a 'shape' goal"),
        ('{"slots": {"1bad": [0, 0]}}', "robot id"),
        ('{"slots": {"a": [true, 0]}}', "must be a number"),
        ('{"shape": "line", "centre": [0, 0], "colour": "red"}', "unknown goal key(s) ['colour']"),
        ('{"slots": {"a": [0, 0]}, "id": [1]}', "id must be a string or an integer"),
    ],
)
def test_malformed_goals_are_rejected_with_a_reason(text, reason):
    with pytest.raises(GoalError) as ex:
        parse_goal(text)
    assert reason in str(ex.value)


def test_oversized_goal_is_rejected():
    with pytest.raises(GoalError, match="characters long"):
        parse_goal(json.dumps({"slots": {f"r{i}": [0, 0] for i in range(5000)}}))


def test_slots_goal_helper_validates():
    assert slots_goal({"a": [1, 2]}, leader="a", goal_id="g").goal_id == "g"
    with pytest.raises(GoalError):
        slots_goal({"a": [float("nan"), 2]})
