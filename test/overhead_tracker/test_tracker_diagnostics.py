"""The tracker's diagnostics level, decided from its status without ROS."""

from __future__ import annotations

from typing import Any

import numpy as np
from tracker_testlib import Setup

from formation_msgs_py.diagnostics import Level
from overhead_tracker.render import SceneRenderer
from overhead_tracker.sources import CameraState
from overhead_tracker.status import (
    RollingStats,
    frame_status,
    heartbeat_status,
    tracker_health,
    tracker_report,
)
from overhead_tracker.tracker import Tracker

IDS = ("jetbot1", "jetbot2")


def _status(tracker: Tracker, image: Any, **kw: Any) -> dict[str, Any]:
    lat = RollingStats()
    lat.add(kw.pop("latency_ms", 12.0))
    return frame_status(
        tracker.process(image),
        IDS,
        stamp_ns=1,
        frame="f.png",
        camera_state=CameraState.STREAMING,
        source={"kind": "folder"},
        frame_rate_hz=10.0,
        latency_ms=lat.summary(),
        processing_ms=lat.summary(),
        intrinsics={"source": "file", "file": "cam.yaml"},
        **kw,
    )


def _health(status: dict[str, Any], since: float | None) -> tuple[Level, str]:
    return tracker_health(status, IDS, seconds_since_frame=since, stale_after_s=2.0, max_latency_ms=250.0)


def test_ok_while_every_robot_is_seen_then_stale_when_frames_stop(
    small: Setup, small_renderer: SceneRenderer
) -> None:
    robots = small.robots.subset(list(IDS))
    tracker = Tracker(small.camera, small.arena, robots, small.pose)
    st = _status(tracker, small_renderer.render({"jetbot1": (0.0, 0.0, 0.0), "jetbot2": (1.0, 0.5, 1.0)}))
    assert _health(st, 0.1) == (Level.OK, "tracking 2 robots at 10.0 Hz")
    level, msg = _health(st, 2.5)  # the same last frame, 2.5 s later: the poses are stale
    assert level is Level.STALE and msg == "no frame for 2.5 s (camera streaming)"
    hb = heartbeat_status(
        IDS, camera_state=CameraState.WAITING, source={}, frame_rate_hz=0.0, seconds_since_frame=None
    )
    assert _health(hb, None) == (Level.STALE, "no frame yet (camera waiting)")


def test_warn_when_a_robot_is_missing(small: Setup, small_renderer: SceneRenderer) -> None:
    tracker = Tracker(small.camera, small.arena, small.robots.subset(list(IDS)), small.pose)
    st = _status(tracker, small_renderer.render({"jetbot1": (0.0, 0.0, 0.0)}))
    assert st["missing"] == ["jetbot2"]  # the tracker really lost it
    assert _health(st, 0.1) == (Level.WARN, "1 of 2 robots not seen: jetbot2")
    slow = _status(tracker, small_renderer.render({"jetbot1": (0.0, 0.0, 0.0)}), latency_ms=400.0)
    level, msg = _health(slow, 0.1)
    assert level is Level.WARN and msg.endswith("frame-to-publish latency p95 400 ms > 250 ms")


def test_errors_outrank_warnings_and_staleness(small: Setup, small_renderer: SceneRenderer) -> None:
    robots = small.robots.subset(list(IDS))
    # no camera pose: no CAL.yaml and no floor marker in the frame, robots seen or not
    no_floor = SceneRenderer(small.camera, small.pose, small.arena.with_floor_markers(set()), robots, seed=1)
    blank = np.full((small.camera.height_px, small.camera.width_px), 128, np.uint8)
    for image, reason in (
        (no_floor.render({"jetbot1": (0.0, 0.0, 0.0)}), "no_camera_pose"),
        (blank, "not_seen"),
    ):
        st = _status(Tracker(small.camera, small.arena, robots), image)
        assert st["missing_reasons"]["jetbot1"] == reason and st["camera_pose"] == "none"
        level, msg = _health(st, 0.1)
        assert level is Level.ERROR
        assert msg.startswith("no camera pose: camera pose needs >= 3 distinct floor markers")
    bad = frame_status(
        None,
        IDS,
        stamp_ns=1,
        frame="x.png",
        camera_state=CameraState.STREAMING,
        source={},
        frame_rate_hz=1.0,
        latency_ms={},
        processing_ms={},
        error="cannot decode x.png",
    )
    assert _health(bad, 0.1) == (Level.ERROR, "last frame: cannot decode x.png")
    gone = heartbeat_status(
        IDS,
        camera_state=CameraState.DISCONNECTED,
        source={"kind": "device", "last_error": "cannot open '/dev/video3'"},
        frame_rate_hz=0.0,
        seconds_since_frame=5.0,
    )
    level, msg = _health(gone, 5.0)
    assert level is Level.ERROR  # disconnected and stale: the error wins
    assert msg == (
        "camera disconnected (cannot open '/dev/video3'); reopening; no frame for 5.0 s (camera disconnected)"
    )
    no_info = heartbeat_status(
        IDS,
        camera_state=CameraState.STREAMING,
        source={},
        frame_rate_hz=0.0,
        seconds_since_frame=None,
        intrinsics={"source": "camera_info", "error": "K is all zero"},
    )
    assert _health(no_info, None)[0] is Level.ERROR
    waiting = frame_status(
        None,
        IDS,
        stamp_ns=1,
        frame="f",
        camera_state=CameraState.STREAMING,
        source={},
        frame_rate_hz=5.0,
        latency_ms={},
        processing_ms={},
        error="no intrinsics yet: waiting for sensor_msgs/CameraInfo on /camera/camera_info",
        intrinsics={"source": "camera_info", "topic": "/camera/camera_info"},
        missing_reason="no_intrinsics",
    )
    level, msg = _health(waiting, 0.1)
    assert level is Level.STALE and msg.startswith("frames are not tracked: no intrinsics yet: waiting for")


def test_report_names_the_node_and_the_camera_and_carries_the_figures(
    small: Setup, small_renderer: SceneRenderer
) -> None:
    tracker = Tracker(small.camera, small.arena, small.robots.subset(list(IDS)), small.pose)
    st = _status(tracker, small_renderer.render({"jetbot1": (0.0, 0.0, 0.0)}), stamp_source="driver")
    st["source"] = {"kind": "device", "capture_rate_hz": 30.0, "dropped": 4}
    rep = tracker_report(
        st,
        IDS,
        name="/lab/overhead_tracker",
        hardware_id="/dev/video0",
        seconds_since_frame=0.2,
        stale_after_s=2.0,
        max_latency_ms=250.0,
    )
    assert (rep.name, rep.hardware_id, rep.level) == ("/lab/overhead_tracker", "/dev/video0", Level.WARN)
    kv = dict(rep.key_values())
    assert kv["frame_rate_hz"] == "10" and kv["capture_rate_hz"] == "30" and kv["frames_dropped"] == "4"
    assert kv["latency_ms_median"] == "12" and kv["robots_missing"] == "[jetbot2]"
    assert kv["source"] == "device" and kv["intrinsics_source"] == "file" and kv["intrinsics"] == "cam.yaml"
    assert kv["stamp_source"] == "driver"
    stale = tracker_report(
        st, IDS, name="n", hardware_id="h", seconds_since_frame=9.0, stale_after_s=2.0, max_latency_ms=250.0
    )
    assert stale.level is Level.STALE and dict(stale.key_values())["robots_missing"] == "[jetbot1, jetbot2]"
