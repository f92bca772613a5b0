"""Frame sources, image-message conversion and status helpers of the live node (no ROS context)."""

from __future__ import annotations

import itertools
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from tracker_testlib import Setup

from overhead_tracker.exceptions import ConfigError, ImageError
from overhead_tracker.render import SceneRenderer
from overhead_tracker.rosimage import image_from_fields, image_to_fields
from overhead_tracker.settings import ImageEffects
from overhead_tracker.sources import (
    CameraState,
    CaptureTiming,
    Frame,
    FrameGrabber,
    ImageFolderSource,
    LatestFrameSlot,
    ReconnectSettings,
    StampSource,
    SyntheticCamera,
    VideoCaptureSource,
    driver_stamp_ns,
    read_image,
)
from overhead_tracker.status import RateMeter, RollingStats, frame_status
from overhead_tracker.tracker import Tracker


class _Clock:
    def __init__(self) -> None:
        self.t = 1_000_000_000

    def __call__(self) -> int:
        self.t += 1_000_000
        return self.t


def test_folder_source_plays_sorted_files_and_ends(tmp_path: Path) -> None:
    for name in ("b.png", "a.png", "c.png"):
        cv2.imwrite(str(tmp_path / name), np.full((8, 8), ord(name[0]), np.uint8))
    (tmp_path / "d.png").write_bytes(b"garbage")
    clock = _Clock()
    src = ImageFolderSource(str(tmp_path), rate_hz=0.0, loop=False, clock=clock)
    frames = [src.read(0.1) for _ in range(5)]
    assert [f.name for f in frames if f] == ["a.png", "b.png", "c.png", "d.png"]
    assert [int(f.image[0, 0]) for f in frames[:3] if f and f.image is not None] == [97, 98, 99]
    assert frames[3] is not None and frames[3].image is None and "cannot decode" in (frames[3].error or "")
    stamps = [f.stamp_ns for f in frames if f]
    assert stamps == sorted(stamps) and len(set(stamps)) == 4
    assert frames[4] is None and src.state is CameraState.ENDED
    looping = ImageFolderSource(str(tmp_path / "*.png"), rate_hz=0.0, loop=True, clock=clock)
    names = [looping.read(0.1) for _ in range(6)]
    assert [f.name for f in names if f] == ["a.png", "b.png", "c.png", "d.png", "a.png", "b.png"]


def test_folder_source_paces_frames(tmp_path: Path) -> None:
    for i in range(3):
        cv2.imwrite(str(tmp_path / f"{i}.png"), np.zeros((4, 4), np.uint8))
    src = ImageFolderSource(str(tmp_path), rate_hz=20.0)
    t0 = time.monotonic()
    got = [src.read(1.0) for _ in range(3)]
    assert all(got) and time.monotonic() - t0 >= 0.09  # three frames at 20 Hz span two periods


def test_read_image_errors(tmp_path: Path) -> None:
    with pytest.raises(ImageError, match="cannot read"):
        read_image(tmp_path / "missing.png")
    (tmp_path / "x.png").write_bytes(b"")
    with pytest.raises(ImageError, match=r"cannot decode x\.png"):
        read_image(tmp_path / "x.png")


class _FakeCapture:
    """A camera that delivers ``frames`` frames, then fails every read."""

    def __init__(self, frames: int, opened: bool = True) -> None:
        self.left, self.opened = frames, opened
        self.released = False

    def isOpened(self) -> bool:  # OpenCV's spelling
        return self.opened

    def read(self) -> tuple[bool, Any]:
        if self.left <= 0:
            return False, None
        self.left -= 1
        return True, np.zeros((4, 4, 3), np.uint8)

    def get(self, prop: int) -> float:
        return 0.0  # what OpenCV's V4L2 backend gives before the first frame, and most others always

    def release(self) -> None:
        self.released = True


def test_reconnect_backoff_grows_and_is_capped() -> None:
    r = ReconnectSettings(initial_s=0.5, factor=2.0, max_s=3.0)
    assert [r.delay_s(n) for n in range(1, 6)] == [0.5, 1.0, 2.0, 3.0, 3.0]
    with pytest.raises(ConfigError):
        ReconnectSettings(initial_s=0.0)


def test_video_source_reports_a_disconnect_and_reopens_with_backoff() -> None:
    caps = [_FakeCapture(2), _FakeCapture(0, opened=False), _FakeCapture(0, opened=False), _FakeCapture(1)]
    opened: list[float] = []

    def opener(target: int | str) -> _FakeCapture:
        opened.append(time.monotonic())
        return caps[len(opened) - 1] if len(opened) <= len(caps) else _FakeCapture(0, opened=False)

    src = VideoCaptureSource(0, reconnect=ReconnectSettings(0.05, 2.0, 1.0), opener=opener)
    assert src.read(0.5) is not None and src.read(0.5) is not None
    assert src.state is CameraState.STREAMING
    assert src.read(0.5) is None  # read fails: the camera is gone
    assert src.state is CameraState.DISCONNECTED and caps[0].released
    assert "read from 0 failed" in (src.info()["last_error"] or "")
    good = None
    for _ in range(10):
        good = src.read(0.5)
        if good is not None:
            break
    assert good is not None and src.state is CameraState.STREAMING
    assert src.info()["reconnect_attempts"] == 3 and src.failures == 0
    # Reopen delays: 0.05 s after the failed read, then 0.1 s and 0.2 s after the failed opens.
    gaps = np.diff(opened)
    assert gaps[1] >= 0.09 and gaps[2] >= 0.18
    assert src.read(0.5) is None and src.state is CameraState.DISCONNECTED  # and it fails again


def test_video_file_plays_to_its_end(tmp_path: Path) -> None:
    path = tmp_path / "clip.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (64, 48))
    assert w.isOpened()
    for i in range(3):
        w.write(np.full((48, 64, 3), 40 * i, np.uint8))
    w.release()
    src = VideoCaptureSource(str(path), rate_hz=0.0, loop=False)
    got = [src.read(0.2) for _ in range(5)]
    assert sum(f is not None for f in got) == 3
    assert src.state is CameraState.ENDED and src.info()["kind"] == "video"


def test_latest_frame_slot_keeps_the_newest() -> None:
    slot = LatestFrameSlot()
    assert slot.read(0.01) is None and slot.state is CameraState.WAITING
    for i in range(3):
        slot.put(Frame(None, i, str(i)))
    f = slot.read(0.01)
    assert f is not None and f.name == "2" and slot.dropped == 2 and slot.read(0.01) is None


def test_synthetic_camera_renders_ground_truth_once(small: Setup) -> None:
    renderer = SceneRenderer(small.camera, small.pose, small.arena, small.robots, seed=2)
    cam = SyntheticCamera(
        renderer, ImageEffects(noise_sigma_dn=2.0, exposure_s=0.01), rate_hz=1000.0, truth_timeout_s=0.5
    )
    assert cam.read(0.01) is None and cam.state is CameraState.WAITING
    cam.update_truth("jetbot1", 5_000_000_000, 0.5, 0.2, 0.3)
    cam.update_truth("jetbot2", 4_000_000_000, -1.0, 0.0, 0.0)  # 1 s older: not drawn
    cam.update_truth("nobody", 5_000_000_000, 0.0, 0.0, 0.0)  # not in robots.yaml: ignored
    f = cam.read(0.01)
    assert f is not None and f.stamp_ns == 5_000_000_000 and set(f.truth) == {"jetbot1"}
    assert cam.read(0.01) is None  # nothing newer: no frame, so no stale pose downstream
    cam.update_truth("jetbot1", 5_100_000_000, 0.52, 0.2, 0.35)
    f2 = cam.read(0.01)
    assert f2 is not None and f2.truth["jetbot1"].vx_mps == pytest.approx(0.2)
    assert f2.truth["jetbot1"].omega_radps == pytest.approx(0.5)
    assert f2.image is not None
    result = Tracker(small.camera, small.arena, small.robots, small.pose).process(f2.image)
    assert set(result.poses) == {"jetbot1"}
    assert result.poses["jetbot1"].x_m == pytest.approx(0.52, abs=0.004)


@pytest.mark.parametrize("encoding", ["bgr8", "rgb8", "mono8"])
def test_image_fields_round_trip_with_row_padding(encoding: str) -> None:
    rng = np.random.default_rng(0)
    bgr = rng.integers(0, 255, (5, 7, 3), dtype=np.uint8)
    if encoding == "mono8":
        src, ch = bgr[:, :, 0].copy(), 1
    else:
        src, ch = (bgr[:, :, ::-1] if encoding == "rgb8" else bgr), 3
    step = 7 * ch + 3
    rows = np.zeros((5, step), np.uint8)
    rows[:, : 7 * ch] = src.reshape(5, -1)
    img = image_from_fields(encoding, 5, 7, step, rows.tobytes())
    expected = bgr[:, :, 0] if encoding == "mono8" else bgr
    np.testing.assert_array_equal(img, expected)
    enc, h, w, st, data = image_to_fields(img)
    assert (enc, h, w) == ("mono8" if encoding == "mono8" else "bgr8", 5, 7)
    np.testing.assert_array_equal(image_from_fields(enc, h, w, st, data), expected)


def test_image_fields_errors() -> None:
    with pytest.raises(ImageError, match="'bgr16' is not supported"):
        image_from_fields("bgr16", 2, 2, 12, bytes(24))
    with pytest.raises(ImageError, match="need height"):
        image_from_fields("mono8", 4, 4, 4, bytes(10))
    with pytest.raises(ImageError, match="step"):
        image_from_fields("bgr8", 4, 4, 4, bytes(64))


def test_status_helpers(small: Setup, small_renderer: SceneRenderer) -> None:
    stats = RollingStats(size=4)
    for v in (1.0, 2.0, 3.0, 4.0, 100.0):
        stats.add(v)
    s = stats.summary()
    assert s["last"] == 100.0 and s["median"] == 3.5  # the first value fell out of the window
    meter = RateMeter(window_s=1.0)
    for k in range(11):
        meter.tick(10.0 + 0.1 * k)
    assert meter.rate_hz(11.0) == pytest.approx(10.0)
    assert meter.rate_hz(20.0) == 0.0
    tracker = Tracker(small.camera, small.arena, small.robots, small.pose)
    result = tracker.process(small_renderer.render({"jetbot2": (0.0, 0.0, 0.0)}))
    st = frame_status(
        result,
        small.robots.ids,
        stamp_ns=7,
        frame="x.png",
        camera_state=CameraState.STREAMING,
        source={"kind": "folder"},
        frame_rate_hz=9.5,
        latency_ms=stats.summary(),
        processing_ms=stats.summary(),
    )
    assert st["seen"] == ["jetbot2"] and st["missing"] == ["jetbot1", "jetbot3", "jetbot4"]
    assert st["missing_reasons"]["jetbot1"] == "not_seen" and st["camera_state"] == "streaming"
    assert st["reprojection_rms_px"] is not None and st["reprojection_rms_px"] < 0.5
    bad = frame_status(
        None,
        small.robots.ids,
        stamp_ns=8,
        frame="y.png",
        camera_state=CameraState.STREAMING,
        source={},
        frame_rate_hz=0.0,
        latency_ms={},
        processing_ms={},
        error="cannot decode y.png",
    )
    assert bad["seen"] == [] and len(bad["missing"]) == 4 and bad["error"] == "cannot decode y.png"
    window_frame = tracker.process(small_renderer.render({"jetbot2": (0.01, 0.0, 0.0)}))
    assert window_frame.floor_errors is None  # no whole-frame search, no floor markers measured
    assert result.floor_errors is not None
    later = frame_status(
        window_frame,
        small.robots.ids,
        stamp_ns=9,
        frame="z.png",
        camera_state=CameraState.STREAMING,
        source={},
        frame_rate_hz=0.0,
        latency_ms={},
        processing_ms={},
        earlier_floor_errors=(result.floor_errors, 1),
    )
    assert later["reprojection_age_frames"] == 1 and later["reprojection_rms_px"] == st["reprojection_rms_px"]


def test_synthetic_frame_is_one_instant(small: Setup) -> None:
    """A robot whose pose of this step is not in yet is moved on to the frame's stamp with its velocity."""
    renderer = SceneRenderer(small.camera, small.pose, small.arena, small.robots, seed=2)
    cam = SyntheticCamera(renderer, ImageEffects(), rate_hz=1000.0, truth_timeout_s=0.5)
    cam.update_truth("jetbot2", 4_900_000_000, 1.00, 0.0, 0.0)
    cam.update_truth("jetbot2", 5_000_000_000, 1.03, 0.0, 0.1)  # 0.3 m/s, 1 rad/s
    cam.update_truth("jetbot1", 5_100_000_000, -1.0, 0.0, 0.0)  # one step later; jetbot2's message not yet in
    snap = cam.snapshot()
    assert snap is not None and snap[0] == 5_100_000_000
    j2 = snap[1]["jetbot2"]
    assert j2.x_m == pytest.approx(1.06) and j2.theta_rad == pytest.approx(0.2)


# -- capture stamps and dropping -----------------------------------------------------------------------


def test_driver_stamp_is_moved_onto_the_node_clock() -> None:
    mono, wall = 5_000_000_000, 1_700_000_000_000_000_000
    # exposed 40 ms before the read: stamped 40 ms before the read time on the node clock
    assert driver_stamp_ns(4960.0, wall, mono, 1.0) == wall - 40_000_000
    assert driver_stamp_ns(0.0, wall, mono, 1.0) is None  # OpenCV's value before a first frame
    assert driver_stamp_ns(-1.0, wall, mono, 1.0) is None  # backends without the property
    assert driver_stamp_ns(float("nan"), wall, mono, 1.0) is None
    assert driver_stamp_ns(3000.0, wall, mono, 1.0) is None  # 2 s old: not this frame's
    assert driver_stamp_ns(1.7e15, wall, mono, 1.0) is None  # a wall-clock timestamp: in the "future"


class _TimedCapture:
    """A camera that exposes a frame, then takes ``transfer_s`` to deliver it; its driver timestamps
    the exposure on CLOCK_MONOTONIC (as V4L2 does) if ``driver_stamps``."""

    def __init__(self, transfer_s: float, driver_stamps: bool, period_s: float = 0.0) -> None:
        self.transfer_s, self.driver_stamps, self.period_s = transfer_s, driver_stamps, period_s
        self.exposures: list[tuple[int, int]] = []  # (wall ns, monotonic ns) of each exposure
        self._pos_msec = 0.0

    def isOpened(self) -> bool:  # OpenCV's spelling
        return True

    def read(self) -> tuple[bool, Any]:
        if self.period_s:
            time.sleep(self.period_s)
        self.exposures.append((time.time_ns(), time.monotonic_ns()))
        time.sleep(self.transfer_s)
        self._pos_msec = self.exposures[-1][1] / 1e6 if self.driver_stamps else 0.0
        img = np.full((4, 4), len(self.exposures) % 256, np.uint8)
        return True, img

    def get(self, prop: int) -> float:
        assert prop == cv2.CAP_PROP_POS_MSEC
        return self._pos_msec

    def release(self) -> None:
        pass


class _FakeClocks:
    """A monotonic clock and a node clock 1.7e18 ns ahead of it; time passes only when told."""

    def __init__(self) -> None:
        self.mono = 10_000_000_000

    def monotonic_ns(self) -> int:
        return self.mono

    def node_ns(self) -> int:
        return self.mono + 1_700_000_000_000_000_000


class _ClockedCapture:
    """Exposes at the current time, then 30 ms pass (the transfer) before the frame is returned."""

    def __init__(self, clocks: _FakeClocks, driver_stamps: bool) -> None:
        self.clocks, self.driver_stamps = clocks, driver_stamps
        self.exposed_node_ns: list[int] = []
        self._pos_msec = 0.0

    def isOpened(self) -> bool:  # OpenCV's spelling
        return True

    def read(self) -> tuple[bool, Any]:
        self.clocks.mono += 3_000_000  # 3 ms since the last read returned
        self.exposed_node_ns.append(self.clocks.node_ns())
        self._pos_msec = self.clocks.mono / 1e6 if self.driver_stamps else 0.0
        self.clocks.mono += 30_000_000  # the transfer
        return True, np.zeros((4, 4), np.uint8)

    def get(self, prop: int) -> float:
        assert prop == cv2.CAP_PROP_POS_MSEC
        return self._pos_msec

    def release(self) -> None:
        pass


def test_device_stamps_are_the_capture_time() -> None:
    clocks = _FakeClocks()
    cap = _ClockedCapture(clocks, driver_stamps=True)
    src = VideoCaptureSource(0, opener=lambda t: cap, clock=clocks.node_ns, monotonic_ns=clocks.monotonic_ns)
    for _ in range(3):
        f = src.read(1.0)
        assert f is not None and f.stamp_source is StampSource.DRIVER
        assert f.stamp_ns == cap.exposed_node_ns[-1]  # not the read time, 30 ms later
    assert src.info()["stamp_source"] == "driver" and src.info()["driver_stamps"] == 3
    # the same with the real clocks: within a few ms of the exposure, well before the read returned
    real = _TimedCapture(transfer_s=0.03, driver_stamps=True)
    src = VideoCaptureSource(0, opener=lambda t: real, clock=time.time_ns)
    for _ in range(3):
        f = src.read(1.0)
        returned = time.time_ns()
        assert f is not None and f.stamp_source is StampSource.DRIVER
        assert abs(f.stamp_ns - real.exposures[-1][0]) < 10_000_000
        assert returned - f.stamp_ns >= 29_000_000


def test_without_a_driver_timestamp_the_stated_latency_is_subtracted() -> None:
    clocks = _FakeClocks()
    cap = _ClockedCapture(clocks, driver_stamps=False)
    timing = CaptureTiming(use_driver_timestamps=True, latency_s=0.03)
    src = VideoCaptureSource(
        0, opener=lambda t: cap, clock=clocks.node_ns, monotonic_ns=clocks.monotonic_ns, timing=timing
    )
    for _ in range(3):
        f = src.read(1.0)
        assert f is not None and f.stamp_source is StampSource.READ_TIME
        assert f.stamp_ns == clocks.node_ns() - 30_000_000  # the read time minus the latency stated
        assert f.stamp_ns == cap.exposed_node_ns[-1]  # = the exposure, as the stated latency is right
    assert src.info()["read_time_stamps"] == 3 and src.info()["capture_latency_s"] == 0.03
    # driver timestamps switched off: the latency is used even when the driver has one
    cap2 = _ClockedCapture(clocks, driver_stamps=True)
    off = VideoCaptureSource(
        0,
        opener=lambda t: cap2,
        clock=clocks.node_ns,
        monotonic_ns=clocks.monotonic_ns,
        timing=CaptureTiming(False, 0.05),
    )
    f = off.read(1.0)
    assert f is not None and f.stamp_source is StampSource.READ_TIME
    assert f.stamp_ns == clocks.node_ns() - 50_000_000


def test_a_slow_consumer_gets_the_newest_frame_and_the_rest_are_dropped() -> None:
    cap = _TimedCapture(transfer_s=0.0, driver_stamps=True, period_s=0.005)  # ~200 frames/s
    grabber = FrameGrabber(VideoCaptureSource(0, opener=lambda t: cap, clock=time.time_ns), poll_s=0.05)
    try:
        got = []
        for _ in range(8):
            f = grabber.read(1.0)
            assert f is not None
            produced = len(cap.exposures)
            index = int(f.image[0, 0]) if f.image is not None else -1
            got.append((index, produced % 256, time.time_ns() - f.stamp_ns))
            time.sleep(0.05)  # processing takes 10 camera frames
        info = grabber.info()
    finally:
        grabber.close()
    # each frame read is the newest there was (one frame may have come in since), never a queued one
    for index, produced, age_ns in got[1:]:
        assert (produced - index) % 256 <= 2, got
        assert age_ns < 40_000_000, got  # a queue would make this grow by ~50 ms per read
    indices = [i for i, _, _ in got]
    assert all((b - a) % 256 >= 2 for a, b in itertools.pairwise(indices))  # frames were skipped
    assert info["dropped"] >= 7 and info["grabbed"] >= info["dropped"] + 8
    assert info["capture_rate_hz"] > 50.0 and info["kind"] == "device"


def test_grabber_reports_the_source_state_and_closes_it(tmp_path: Path) -> None:
    for i in range(2):
        cv2.imwrite(str(tmp_path / f"{i}.png"), np.zeros((4, 4), np.uint8))
    g = FrameGrabber(ImageFolderSource(str(tmp_path), rate_hz=50.0), poll_s=0.02)
    try:
        assert g.read(1.0) is not None
        deadline = time.monotonic() + 2.0
        while g.state is not CameraState.ENDED and time.monotonic() < deadline:
            time.sleep(0.01)
        assert g.state is CameraState.ENDED
    finally:
        g.close()
    assert g.read(0.01) is None
