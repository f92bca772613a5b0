"""/formation/world: round trip, and hostile or malformed messages rejected with a reason."""

from __future__ import annotations

import contextlib
import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from formation_msgs_py.world import WorldError, WorldInfo, world_from_json, world_to_json

INFO = WorldInfo(
    12.5,
    (-3.5, 3.5, -1.5, 1.5),
    0.2,
    {"jetbot1": 0.08, "jetbot2": 0.07},
    (("box", ((1.0, -0.4), (2.0, -0.4), (2.0, 0.6), (1.0, 0.6)), (0.0, 0.2)),),
)


def test_round_trip() -> None:
    assert world_from_json(world_to_json(INFO)) == INFO


@pytest.mark.parametrize(
    ("mutate", "why"),
    [
        (lambda d: d.update(schema="x"), "not a formation_world"),
        (lambda d: d.update(d_min=-1), "d_min"),
        (lambda d: d.update(arena=[1, 0, 0, 1]), "empty"),
        (lambda d: d["robots"].update(jetbot1=float("nan")), "finite"),
        (lambda d: d["obstacles"][0].update(vertices=[[0, 0], [1, 1]]), "3 to"),
        (lambda d: d["obstacles"][0].update(velocity=[1, "a"]), "number"),
        (lambda d: d.update(robots={}), "robots"),
    ],
)
def test_malformed_messages_are_rejected_with_a_reason(mutate, why) -> None:  # type: ignore[no-untyped-def]
    d = json.loads(world_to_json(INFO))
    mutate(d)
    with pytest.raises(WorldError, match=why):
        world_from_json(json.dumps(d))


def test_oversized_and_deep_messages_are_rejected() -> None:
    with pytest.raises(WorldError):
        world_from_json("[" * 100_000)
    with pytest.raises(WorldError, match="characters"):
        world_from_json(" " * 300_000)


@settings(max_examples=300, deadline=None)
@given(st.text(max_size=300))
def test_random_text_is_rejected_or_parsed_never_crashes(text: str) -> None:
    with contextlib.suppress(WorldError):
        world_from_json(text)
