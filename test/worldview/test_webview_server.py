"""The Foxglove side of the web view: a client speaking the Foxglove WebSocket protocol (the probe:
``websockets`` + the protobuf schema the server advertises) receives the scene that was fed in."""

from __future__ import annotations

import asyncio
import threading
import time

import pytest

pytest.importorskip("foxglove")
pytest.importorskip("websockets")
pytest.importorskip("google.protobuf")

from formation_planner.scene import MarkerAction, WorldModel, scene_entities
from formation_planner.webview import SCENE_CHANNEL, STATUS_CHANNEL, SceneServer, WebViewError
from formation_planner.webview_probe import collect, robots_in, stamp_ns, summarise

ARENA = ((-3.5, -1.5), (3.5, -1.5), (3.5, 1.5), (-3.5, 1.5), (-3.5, -1.5))
POSES = {"jetbot1": (1.25, 0.5, 0.3), "jetbot2": (-2.0, -0.75, 3.0)}


class Feeder:
    """Publishes the scene of a world model at 20 Hz on a thread; ``drop`` removes a robot's pose."""

    def __init__(self, server: SceneServer, model: WorldModel) -> None:
        self.server, self.model = server, model
        self.lock = threading.Lock()
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self) -> None:
        while not self.stop.is_set():
            now = time.time()
            with self.lock:
                for rid, (x, y, th) in POSES.items():
                    self.model.on_pose(rid, x, y, th, now)
                snap = self.model.snapshot(now)
            self.server.publish(
                scene_entities(snap), time.time_ns(), {"state": "planning", "robots": list(POSES)}
            )
            time.sleep(0.05)

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=2.0)


@pytest.fixture
def served():
    model = WorldModel(list(POSES))
    model.add_marker_topic("/formation/markers")
    model.on_markers(
        "/formation/markers", [MarkerAction("add", "arena", 0, "line_strip", ARENA)], time.time()
    )
    server = SceneServer("127.0.0.1", 0)
    feeder = Feeder(server, model)
    try:
        yield server, model, feeder
    finally:
        feeder.close()
        server.stop()


def test_a_client_receives_the_arena_and_the_robots_where_they_were_fed(served):
    server, _, _ = served
    rec = asyncio.run(collect(f"ws://127.0.0.1:{server.port}", seconds=10.0, min_scenes=5))
    assert {SCENE_CHANNEL, STATUS_CHANNEL} <= set(rec.channels)
    assert rec.channels[SCENE_CHANNEL]["schemaName"] == "foxglove.SceneUpdate"
    assert len(rec.scenes) >= 5
    _, _, scene = rec.scenes[-1]
    ents = {e["id"]: e for e in scene["entities"]}
    arena = ents["arena"]["lines"][0]
    assert arena["type"] == "LINE_LOOP"
    pts = [(p.get("x", 0.0), p.get("y", 0.0)) for p in arena["points"]]
    assert pts == list(ARENA[:-1])
    robots = robots_in(scene)
    assert set(robots) == set(POSES)
    for rid, (x, y, _) in POSES.items():
        assert robots[rid][:2] == pytest.approx((x, y), abs=1e-9)
        assert ents[f"robot/{rid}"]["texts"][0]["text"] == rid  # robot ids as labels
        assert ents[f"robot/{rid}"]["frame_id"] == "world"
    assert rec.statuses and rec.statuses[-1][1]["state"] == "planning"
    s = summarise(rec)
    assert s["rate_hz"] > 5.0  # fed at 20 Hz; loose on a loaded machine


def test_a_robot_that_disappears_is_deleted_in_the_viewer(served):
    server, model, feeder = served
    out: dict = {}
    client = threading.Thread(
        target=lambda: out.update(rec=asyncio.run(collect(f"ws://127.0.0.1:{server.port}", seconds=3.0)))
    )
    client.start()
    time.sleep(1.0)
    with feeder.lock:
        gone = POSES.pop("jetbot2")
        model._poses.pop("jetbot2")
    try:
        client.join(timeout=15.0)
    finally:
        POSES["jetbot2"] = gone
    scenes = [sc for _, _, sc in out["rec"].scenes]
    k = next(
        i
        for i, sc in enumerate(scenes)
        if any(d.get("id") == "robot/jetbot2" for d in sc.get("deletions", []))
    )
    assert "jetbot2" in robots_in(scenes[k - 1])  # the client had it...
    (deletion,) = [d for d in scenes[k]["deletions"] if d["id"] == "robot/jetbot2"]
    # Foxglove deletes only entities stamped before the deletion: it must be later than the last pose
    assert stamp_ns(deletion["timestamp"]) > robots_in(scenes[k - 1])["jetbot2"][2]
    assert all("jetbot2" not in robots_in(sc) for sc in scenes[k:])  # ...and it is gone from then on
    assert "jetbot1" in robots_in(scenes[-1])


def test_a_port_in_use_is_a_one_line_error():
    a = SceneServer("127.0.0.1", 0)
    try:
        with pytest.raises(WebViewError, match=f"cannot listen on 127.0.0.1:{a.port}"):
            SceneServer("127.0.0.1", a.port)
    finally:
        a.stop()
