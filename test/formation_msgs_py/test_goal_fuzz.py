"""Hostile goal messages at the wire boundary (formation_msgs_py.goal), fuzzed with hypothesis.

Every entry point that reads a goal from outside (``parse_goal``, ``load_goal_json``,
``goal_text_from_cdr``) must answer any input with a result or a ``GoalError`` whose reason is one
bounded line: never another exception (a ``RecursionError`` or ``ValueError`` would stop the planner
node). The named cases are the ones a newcomer found (issue 10); the properties check the rest.
"""

from __future__ import annotations

import contextlib
import json
import math
import struct

import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from formation_msgs_py.goal import (
    MAX_GOAL_BYTES,
    MAX_GOAL_DEPTH,
    MAX_NUMBER_CHARS,
    MAX_REASON_CHARS,
    SHAPES,
    GoalError,
    GoalRequest,
    check_goal_text,
    goal_text_from_cdr,
    load_goal_json,
    parse_goal,
)

FUZZ = settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow])
#: Generating nested JSON is slower: fewer examples.
FUZZ_JSON = settings(FUZZ, max_examples=400)


def cdr_string(text: str | bytes, head: bytes = b"\x00\x01\x00\x00", little: bool = True) -> bytes:
    """A serialised std_msgs/String (the layout rclpy's serialize_message produces)."""
    body = text.encode("utf-8") if isinstance(text, str) else text
    n = struct.pack("<I" if little else ">I", len(body) + 1)
    return head + n + body + b"\x00"


def rejected(text: str) -> GoalError:
    with pytest.raises(GoalError) as ex:
        parse_goal(text)
    return ex.value


# -- the named cases ---------------------------------------------------------------------------------


def test_deep_nesting_is_a_plain_rejection_not_a_recursion_error():
    ex = rejected("[" * 1000)
    assert "1000 levels deep" in str(ex) and f"more than {MAX_GOAL_DEPTH}" in str(ex)
    # also deep inside an otherwise valid goal, and with objects
    assert "levels deep" in str(
        rejected('{"shape": "line", "centre": [0, 0], "id": ' + "[" * 50 + "]" * 50 + "}")
    )
    assert "levels deep" in str(rejected('{"a":' * 600 + "1" + "}" * 600))


def test_a_5000_digit_number_is_a_plain_rejection_not_a_value_error():
    ex = rejected('{"slots": {"jetbot1": [' + "9" * 5000 + ", 0]}}")
    assert "5000 characters long" in str(ex)
    assert "characters long" in str(rejected('{"shape": "line", "centre": [0.' + "1" * 400 + ", 0]}"))
    assert "characters long" in str(rejected('{"shape": "line", "centre": [1e' + "9" * 40 + ", 0]}"))


def test_brackets_and_digits_inside_strings_do_not_count():
    g = parse_goal('{"shape": "line", "centre": [0, 0], "id": "' + "[" * 50 + "9" * 60 + '"}')
    assert g.goal_id == "[" * 50 + "9" * 60


def test_duplicate_keys_are_rejected_at_every_level():
    assert "duplicate key 'shape'" in str(rejected('{"shape": "line", "centre": [0, 0], "shape": "V"}'))
    ex = rejected('{"slots": {"jetbot1": [0, 0], "jetbot1": [1, 1]}}')
    assert "duplicate key 'jetbot1'" in str(ex)


def test_lone_surrogates_are_rejected_raw_or_escaped_and_pairs_are_fine():
    assert "lone surrogate U+D800" in str(rejected('{"shape": "line", "centre": [0, 0], "id": "\\ud800"}'))
    assert "lone surrogate U+DC00" in str(rejected('{"slots": {"a": [0, 0]}, "id": "x\\udc00"}'))
    assert "lone surrogate U+DFFF" in str(rejected('{"shape": "line", "centre": [0, 0], "\\udfff": 1}'))
    assert "lone surrogate U+D83D at character" in str(rejected('{"id": "\ud83d"}'))
    g = parse_goal('{"shape": "line", "centre": [0, 0], "id": "\\ud83d\\ude00"}')
    assert g.goal_id == "\U0001f600"


def test_oversized_text_is_rejected_before_parsing():
    ex = rejected(" " * (MAX_GOAL_BYTES + 1))
    assert f"more than {MAX_GOAL_BYTES}" in str(ex)
    ex = rejected('{"id": "' + "é" * (MAX_GOAL_BYTES // 2) + '"}')  # few characters, many bytes
    assert "bytes long" in str(ex)


def test_a_rejection_carries_the_goal_id_when_it_could_be_read():
    assert rejected('{"shape": "blob", "centre": [0, 0], "id": "g7"}').goal_id == "g7"
    assert rejected('{"shape": "blob", "centre": [0, 0], "id": 42}').goal_id == "42"
    assert rejected('{"shape": "blob", "id": "g7"').goal_id is None  # not JSON: no id


def test_reasons_are_short_whatever_the_goal_quotes():
    ex = rejected('{"slots": {"a": "' + "x" * 60000 + '"}}')
    assert len(str(ex)) <= MAX_REASON_CHARS and "must be [x, y]" in str(ex)


def test_cdr_decoding_matches_the_wire_and_rejects_malformed_messages():
    assert goal_text_from_cdr(cdr_string('{"a": "é"}')) == '{"a": "é"}'
    assert goal_text_from_cdr(cdr_string("abc", b"\x00\x00\x00\x00", little=False)) == "abc"
    assert goal_text_from_cdr(cdr_string("ab") + b"\x00\x00") == "ab"  # alignment padding
    assert goal_text_from_cdr(b"\x00\x01\x00\x00\x01\x00\x00\x00\x00") == ""
    cases = {
        b"\x00\x01": "too short",
        b"\x12\x34\x00\x00\x01\x00\x00\x00\x00": "unknown CDR encapsulation",
        b"\x00\x01\x00\x00\xff\xff\x00\x00ab\x00": "truncated",
        cdr_string(b"\xff\xfe"): "not UTF-8: byte 0xff at offset 0",
        cdr_string(b"ok\x00no"): "NUL byte at offset 2",
        b"\x00\x01\x00\x00\x02\x00\x00\x00ab": "not NUL-terminated",
        cdr_string("x") + b"\x00" * 8: "unexpected bytes",
        cdr_string("x" * (MAX_GOAL_BYTES + 100)): "bytes long, more than",
    }
    for data, reason in cases.items():
        with pytest.raises(GoalError, match=reason.replace("(", r"\(")):
            goal_text_from_cdr(data)


def test_cdr_layout_is_what_rosbags_serialises():
    """An independent serialiser (rosbags, the bag library) agrees with the decoder."""
    rosbags = pytest.importorskip("rosbags.typesys")
    store = rosbags.get_typestore(rosbags.Stores.ROS2_JAZZY)
    String = store.types["std_msgs/msg/String"]
    for text in ("", "{}", '{"shape": "line", "centre": [0, 0]}', "é\U0001f600"):
        assert goal_text_from_cdr(store.serialize_cdr(String(data=text), "std_msgs/msg/String")) == text


# -- properties -------------------------------------------------------------------------------------

json_leaf = (
    st.none()
    | st.booleans()
    | st.integers(min_value=-(10**40), max_value=10**40)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=20)
)
json_value = st.recursive(
    json_leaf,
    lambda children: (
        st.lists(children, max_size=5) | st.dictionaries(st.text(max_size=8), children, max_size=5)
    ),
    max_leaves=40,
)
coord = st.floats(min_value=-10, max_value=10, allow_nan=False) | json_leaf
point = st.lists(coord, min_size=2, max_size=2) | json_value
robot = st.sampled_from(["jetbot1", "jetbot2", "jetbot3", "robot_7"]) | st.text(max_size=6)
goal_id = st.text(max_size=12) | st.integers(min_value=-(10**30), max_value=10**30) | json_leaf
extras = {"leader": robot | json_leaf, "id": goal_id}
finite = st.floats(min_value=-10, max_value=10, allow_nan=False)
good_id = st.sampled_from(["jetbot1", "jetbot2", "jetbot3", "robot_7"])
good = {"leader": good_id, "id": st.text(max_size=12) | st.integers(min_value=-1000, max_value=1000)}
#: Goals that are well formed, or mostly, with wrong parts mixed in: the checks past the JSON layer.
near_goal = st.one_of(
    st.fixed_dictionaries(
        {"shape": st.sampled_from(SHAPES), "centre": st.lists(finite, min_size=2, max_size=2)},
        optional={"heading": finite, "spacing": st.floats(min_value=0.01, max_value=5), **good},
    ),
    st.fixed_dictionaries(
        {"slots": st.dictionaries(good_id, st.lists(finite, min_size=2, max_size=2), min_size=1)},
        optional=good,
    ),
    st.fixed_dictionaries(
        {"shape": st.sampled_from([*SHAPES, "v", "Line", "hexagon"]) | json_leaf, "centre": point},
        optional={"heading": coord, "spacing": coord, "center": point, "slots": json_value, **extras},
    ),
    st.fixed_dictionaries(
        {"slots": st.dictionaries(robot, point, max_size=4) | json_value},
        optional={"spacing": coord, "heading": coord, **extras},
    ),
    st.dictionaries(st.text(max_size=8), json_value, max_size=4),
)


def _answer(text: str) -> GoalRequest | GoalError:
    try:
        req = parse_goal(text)
    except GoalError as ex:  # the only exception allowed
        assert str(ex) and len(str(ex)) <= MAX_REASON_CHARS and "\n" not in str(ex)
        event(f"rejected: {str(ex).split(' ')[0]} {str(ex).split(' ')[1] if ' ' in str(ex) else ''}")
        return ex
    event(f"accepted: a {req.kind} goal")
    return req


@FUZZ
@given(st.text(max_size=300))
def test_any_text_is_a_goal_or_a_reason(text):
    _answer(text)


@FUZZ
@given(st.binary(max_size=300))
def test_any_bytes_decoded_any_way_are_a_goal_or_a_reason(data):
    for text in (
        data.decode("latin-1"),
        data.decode("utf-8", "surrogateescape"),
        data.decode("utf-8", "replace"),
    ):
        _answer(text)
    try:
        goal_text_from_cdr(data)
    except GoalError as ex:
        assert str(ex)
    with contextlib.suppress(GoalError):  # not UTF-8, or a NUL byte inside
        _answer(goal_text_from_cdr(cdr_string(data)))


@FUZZ_JSON
@given(json_value)
def test_any_json_value_is_a_goal_or_a_reason(value):
    _answer(json.dumps(value))


@FUZZ_JSON
@given(near_goal)
def test_goals_near_the_schema_parse_to_valid_requests_or_a_reason(d):
    out = _answer(json.dumps(d))
    if isinstance(out, GoalRequest):
        # a request that parsed is finite, well-formed and reads back the same
        assert (out.shape is None) != (out.slots is None)
        pts = [out.centre] if out.centre is not None else list(out.slots.values())  # type: ignore[union-attr]
        assert all(math.isfinite(c) for p in pts for c in p) and out.spacing > 0
        assert parse_goal(out.to_json()).to_dict() == out.to_dict()


@FUZZ
@given(st.integers(min_value=1, max_value=40), st.sampled_from("[{"), st.integers(min_value=1, max_value=60))
def test_depth_and_number_bounds_are_exact(depth, bracket, digits):
    nest = ('{"k":' * depth + "0" + "}" * depth) if bracket == "{" else ("[" * depth + "0" + "]" * depth)
    if depth > MAX_GOAL_DEPTH:
        with pytest.raises(GoalError, match="levels deep"):
            check_goal_text(nest)
    else:
        check_goal_text(nest)
        load_goal_json(nest)
    number = "[" + "7" * digits + "]"
    if digits > MAX_NUMBER_CHARS:
        with pytest.raises(GoalError, match="characters long"):
            check_goal_text(number)
    else:
        assert load_goal_json(number) == [int("7" * digits)]


@FUZZ
@given(st.text(max_size=200))
def test_text_sent_as_a_message_reads_back_unchanged(text):
    assume("\x00" not in text)
    try:
        wire = cdr_string(text)
    except UnicodeEncodeError:
        return  # a lone surrogate cannot be sent as UTF-8 at all
    assert goal_text_from_cdr(wire) == text
