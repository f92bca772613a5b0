"""Frame sources of the live tracker (pure: no ROS; the node feeds the topic and synthetic sources).

Every source has ``read(timeout_s) -> Frame | None`` (blocking at most ``timeout_s``), a
:class:`CameraState` and ``close()``. Frames carry their capture stamp in nanoseconds of the clock the
source was given (the node passes its ROS clock), and say where it came from (:class:`StampSource`):

* a V4L2 device: the driver's buffer timestamp (``CAP_PROP_POS_MSEC``, ``CLOCK_MONOTONIC``) moved onto
  the source's clock, when it is usable (positive, in the past, at most ``max_driver_age_s`` old);
  otherwise the time the frame was read minus the configured ``latency_s`` (:class:`CaptureTiming`);
* video files and folders: the time the frame was read minus ``latency_s``;
* the image topic: the message's header stamp (the camera driver's);
* the synthetic camera: the ground-truth stamp of the poses rendered.

Frames that arrive faster than they are processed are dropped, newest wins, never queued: a device
(and a folder or video played at a rate) is read by a :class:`FrameGrabber` thread into a
:class:`LatestFrameSlot`, as image messages are by their subscription.

Entry points
------------
:class:`ImageFolderSource`
    Image files (sorted by name) played at a rate, optionally looping.
:class:`VideoCaptureSource`
    A V4L2 device or a video file through ``cv2.VideoCapture``; a failed read marks the camera
    ``DISCONNECTED`` and it is reopened with exponential backoff (:class:`ReconnectSettings`).
:class:`LatestFrameSlot`
    One-slot, newest-wins buffer between a subscription callback and the detection thread.
:class:`FrameGrabber`
    Reads any source in its own thread into a :class:`LatestFrameSlot` (frames are dropped, not queued).
:class:`CaptureTiming`, :class:`StampSource`, :func:`driver_stamp_ns`
    How capture stamps are made.
:class:`SyntheticCamera`
    Renders the robots' latest ground-truth poses (:class:`~overhead_tracker.render.SceneRenderer`).
:func:`read_image`, :func:`write_image`
    Image files in and out, with an :class:`~overhead_tracker.exceptions.ImageError` for unreadable
    files and an :class:`~overhead_tracker.exceptions.OutputError` for unwritable ones.
:func:`expand_images`
    Sorted file list of a glob pattern or a directory.
"""

from __future__ import annotations

import glob
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Any, Protocol

import cv2
import numpy as np
from numpy.typing import NDArray

from ._validate import check_ranges
from .exceptions import ConfigError, ImageError, OutputError, TrackerError
from .render import RobotState, SceneRenderer
from .settings import ImageEffects

#: Clock giving nanoseconds (the node passes its ROS clock).
Clock = Callable[[], int]

#: Image file suffixes picked from a directory.
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm")


class CameraState(Enum):
    """State of a frame source, reported on ``/tracker/status``."""

    STARTING = "starting"
    STREAMING = "streaming"
    WAITING = "waiting"  # no input yet (no ground truth, no image message)
    DISCONNECTED = "disconnected"  # reads fail; reopening with backoff
    ENDED = "ended"  # a folder or video file played to its end (no loop)


class StampSource(Enum):
    """Where a frame's capture stamp comes from."""

    DRIVER = "driver"  # the V4L2 buffer timestamp
    READ_TIME = "read_time"  # the time the frame was read, minus the configured latency
    HEADER = "header"  # the image message's header stamp
    GROUND_TRUTH = "ground_truth"  # the stamp of the poses the synthetic camera rendered


@dataclass(frozen=True, eq=False)
class Frame:
    """One captured frame.

    Attributes
    ----------
    image : ndarray (H, W) or (H, W, 3), uint8, or None
        None when the file could not be decoded (see ``error``).
    stamp_ns : int
        Capture time, ns.
    name : str
        File name, or a running frame number.
    error : str or None
        Why ``image`` is None.
    truth : dict robot id -> RobotState
        Poses rendered (synthetic camera only).
    stamp_source : StampSource
    """

    image: NDArray[np.uint8] | None
    stamp_ns: int
    name: str
    error: str | None = None
    truth: dict[str, RobotState] = field(default_factory=dict)
    stamp_source: StampSource = StampSource.READ_TIME


@dataclass(frozen=True)
class CaptureTiming:
    """How a camera's frames are stamped.

    Attributes
    ----------
    use_driver_timestamps : bool
        Use the V4L2 buffer timestamp of a device (``CAP_PROP_POS_MSEC``) when it is usable.
    latency_s : float
        Time from exposure to the frame being read, subtracted from the read time when there is no
        usable driver timestamp (and for video files and folders), s.
    max_driver_age_s : float
        A driver timestamp older than this when the frame is read is not trusted, s.
    """

    use_driver_timestamps: bool = True
    latency_s: float = field(default=0.0, metadata={"ge": 0.0})
    max_driver_age_s: float = field(default=1.0, metadata={"gt": 0.0})

    def __post_init__(self) -> None:
        check_ranges(self, "timing")


def driver_stamp_ns(
    pos_msec: float, read_clock_ns: int, read_monotonic_ns: int, max_age_s: float
) -> int | None:
    """A V4L2 buffer timestamp moved onto another clock, or None when it is not usable.

    Parameters
    ----------
    pos_msec : float
        ``CAP_PROP_POS_MSEC`` of a V4L2 capture: the buffer timestamp, ``CLOCK_MONOTONIC``, ms
        (OpenCV returns 0 before the first frame, other backends a position or -1).
    read_clock_ns, read_monotonic_ns : int
        The target clock and ``time.monotonic_ns()`` read together, right after the frame, ns.
    max_age_s : float
        A timestamp older than this (or in the future) is rejected, s.

    Returns
    -------
    int or None
        Capture time on the target clock, ns.
    """
    if not (math.isfinite(pos_msec) and pos_msec > 0):
        return None
    age_ns = read_monotonic_ns - round(pos_msec * 1e6)
    if age_ns < -1_000_000 or age_ns > max_age_s * 1e9:  # 1 ms of rounding allowed
        return None
    return read_clock_ns - max(0, age_ns)


class FrameSource(Protocol):
    """What the node needs from a source."""

    @property
    def state(self) -> CameraState: ...

    def read(self, timeout_s: float) -> Frame | None: ...

    def close(self) -> None: ...

    def info(self) -> dict[str, Any]: ...


def read_image(path: str | Path) -> NDArray[np.uint8]:
    """Read an image file as grey or BGR uint8.

    Raises
    ------
    ImageError
        If the file is missing, unreadable, corrupt or not 8-bit.
    """
    p = Path(path)
    try:
        raw = np.fromfile(p, dtype=np.uint8)
    except OSError as ex:
        raise ImageError(f"cannot read {p}: {ex.strerror or ex}") from None
    img = cv2.imdecode(raw, cv2.IMREAD_UNCHANGED) if raw.size else None
    if img is None:
        raise ImageError(f"cannot decode {p.name}: not a readable image (corrupt or unknown format)")
    if img.dtype != np.uint8:
        raise ImageError(f"{p.name}: only 8-bit images are supported, got {img.dtype}")
    if img.ndim == 3 and img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    return np.asarray(img, dtype=np.uint8)


def write_image(path: str | Path, image: NDArray[np.uint8]) -> None:
    """Write an image file; the format follows the suffix (``.png``, ``.jpg``...).

    Raises
    ------
    OutputError
        If the suffix is not an image format OpenCV writes, or the file cannot be written.
    """
    p = Path(path)
    ext = p.suffix.lower()
    try:
        ok, buf = cv2.imencode(ext, image) if ext else (False, None)
    except cv2.error:
        ok, buf = False, None
    if not ok or buf is None:
        raise OutputError(
            f"cannot write {p}: {ext or 'no suffix'!r} is not an image format (use .png or .jpg)"
        )
    try:
        p.write_bytes(buf.tobytes())
    except OSError as ex:
        raise OutputError(f"cannot write {p}: {ex.strerror or ex}") from None


def expand_images(pattern: str) -> list[Path]:
    """Image files of a glob pattern (``'dir/*.png'``) or a directory, sorted by file name.

    Raises
    ------
    ConfigError
        If nothing matches.
    """
    p = Path(pattern)
    if p.is_dir():
        files = [f for f in p.iterdir() if f.suffix.lower() in IMAGE_SUFFIXES]
    else:
        files = [Path(f) for f in glob.glob(pattern) if Path(f).is_file()]
    if not files:
        raise ConfigError(f"no image files match {pattern!r}")
    return sorted(files, key=lambda f: (f.name, str(f)))


class _Pacer:
    """Sleeps so that frames come at most ``rate_hz`` per second (0: no pacing)."""

    def __init__(self, rate_hz: float) -> None:
        self.period_s = 1.0 / rate_hz if rate_hz > 0 else 0.0
        self.next_s = time.monotonic()

    def wait(self, timeout_s: float) -> bool:
        """True when the next frame is due (after sleeping at most ``timeout_s``)."""
        delay = self.next_s - time.monotonic()
        if delay > timeout_s:
            time.sleep(max(0.0, timeout_s))
            return False
        if delay > 0:
            time.sleep(delay)
        now = time.monotonic()
        self.next_s = max(self.next_s + self.period_s, now - self.period_s) if self.period_s else now
        return True


class ImageFolderSource:
    """Plays image files sorted by name at ``rate_hz``, stamping each with the time it was read.

    Parameters
    ----------
    pattern : str
        Glob pattern or directory (see :func:`expand_images`).
    rate_hz : float
        Frames per second (0: as fast as they are read).
    loop : bool
        Start again after the last file (else the state becomes ``ENDED``).
    clock : callable returning ns
    latency_s : float
        Subtracted from the read time, s.
    """

    def __init__(
        self,
        pattern: str,
        rate_hz: float,
        loop: bool = False,
        clock: Clock = time.time_ns,
        latency_s: float = 0.0,
    ) -> None:
        self.files = expand_images(pattern)
        self.loop = loop
        self.clock = clock
        self.latency_ns = round(latency_s * 1e9)
        self.state = CameraState.STARTING
        self._pacer = _Pacer(rate_hz)
        self._index = 0
        self.errors = 0

    def read(self, timeout_s: float) -> Frame | None:
        if self._index >= len(self.files):
            if not self.loop:
                self.state = CameraState.ENDED
                time.sleep(max(0.0, timeout_s))
                return None
            self._index = 0
        if not self._pacer.wait(timeout_s):
            return None
        path = self.files[self._index]
        self._index += 1
        stamp = self.clock() - self.latency_ns
        try:
            img: NDArray[np.uint8] | None = read_image(path)
            err = None
        except ImageError as ex:
            img, err = None, str(ex)
            self.errors += 1
        self.state = CameraState.STREAMING
        return Frame(img, stamp, path.name, err)

    def close(self) -> None:
        self.state = CameraState.ENDED

    def info(self) -> dict[str, Any]:
        return {"kind": "folder", "files": len(self.files), "next": self._index, "decode_errors": self.errors}


@dataclass(frozen=True)
class ReconnectSettings:
    """Backoff of a camera that stops delivering frames.

    Attributes
    ----------
    initial_s : float
        Delay before the first reopen, s.
    factor : float
        Growth of the delay after each failed reopen.
    max_s : float
        Longest delay, s.
    """

    initial_s: float = field(default=0.5, metadata={"gt": 0.0})
    factor: float = field(default=2.0, metadata={"ge": 1.0})
    max_s: float = field(default=8.0, metadata={"gt": 0.0})

    def __post_init__(self) -> None:
        check_ranges(self, "reconnect")

    def delay_s(self, failures: int) -> float:
        """Delay before reopen attempt number ``failures`` (1-based), s."""
        return float(min(self.max_s, self.initial_s * self.factor ** max(0, failures - 1)))


class CaptureLike(Protocol):
    """The part of ``cv2.VideoCapture`` used (tests pass a fake)."""

    def isOpened(self) -> bool: ...  # OpenCV's spelling

    def read(self) -> tuple[bool, Any]: ...

    def get(self, prop: int) -> float: ...

    def release(self) -> None: ...


class VideoCaptureSource:
    """A V4L2 device (index or ``/dev/videoN``) or a video file through ``cv2.VideoCapture``.

    A failed read of a device (or of a file, before its end) marks the camera ``DISCONNECTED``; it is
    released and reopened after ``ReconnectSettings.delay_s(n)`` for the n-th consecutive failure.
    A video file that ends loops (``loop``) or ends the source (``ENDED``). Stamps: see the module
    docstring and :class:`CaptureTiming`. Read a device through a :class:`FrameGrabber` (its driver
    queues a few buffers; reading slower than it delivers would hand out ever older frames).

    Parameters
    ----------
    target : int or str
        Device index, device path or video file.
    rate_hz : float
        Pace reads at this rate (0: as fast as the device delivers; use it for video files).
    loop : bool
        Restart a video file at its end.
    reconnect : ReconnectSettings
    clock : callable returning ns
    opener : callable, optional
        ``target -> capture`` (default ``cv2.VideoCapture``); tests pass a fake.
    timing : CaptureTiming
    monotonic_ns : callable returning ns
        The clock of V4L2 buffer timestamps (``time.monotonic_ns``; tests pass a fake).
    """

    def __init__(
        self,
        target: int | str,
        rate_hz: float = 0.0,
        loop: bool = False,
        reconnect: ReconnectSettings | None = None,
        clock: Clock = time.time_ns,
        opener: Callable[[int | str], CaptureLike] | None = None,
        timing: CaptureTiming | None = None,
        monotonic_ns: Clock = time.monotonic_ns,
    ) -> None:
        self.target = target
        self.is_file = isinstance(target, str) and Path(target).is_file()
        self.loop = loop
        self.reconnect = reconnect or ReconnectSettings()
        self.clock = clock
        self.timing = timing or CaptureTiming()
        self.monotonic_ns = monotonic_ns
        self.driver_stamps = 0  # frames stamped with the driver's timestamp
        self.read_time_stamps = 0  # frames stamped with the read time minus the latency
        self.last_stamp_source: StampSource | None = None
        self._opener: Callable[[int | str], CaptureLike] = opener or (lambda t: cv2.VideoCapture(t))
        self._pacer = _Pacer(rate_hz)
        self._cap: CaptureLike | None = None
        self._count = 0
        self.failures = 0  # consecutive failed opens / reads
        self.reconnects = 0  # reopen attempts so far
        self._opens = 0
        self.last_error: str | None = None
        self._retry_at = 0.0
        self.state = CameraState.STARTING

    def _open(self) -> bool:
        self._opens += 1
        self.reconnects = self._opens - 1
        try:
            cap = self._opener(self.target)
        except Exception as ex:  # any backend failure counts as a disconnected camera
            cap, self.last_error = None, f"cannot open {self.target!r}: {ex}"
        if cap is None or not cap.isOpened():
            if cap is not None:
                cap.release()
            self.last_error = self.last_error or f"cannot open {self.target!r}"
            self._fail()
            return False
        self._cap = cap
        return True

    def _fail(self) -> None:
        self.failures += 1
        self.state = CameraState.DISCONNECTED
        self._retry_at = time.monotonic() + self.reconnect.delay_s(self.failures)

    def read(self, timeout_s: float) -> Frame | None:
        if self.state is CameraState.ENDED:
            time.sleep(max(0.0, timeout_s))
            return None
        if self._cap is None:
            wait = self._retry_at - time.monotonic()
            if wait > timeout_s:
                time.sleep(max(0.0, timeout_s))
                return None
            if wait > 0:
                time.sleep(wait)
            if not self._open():
                return None
        assert self._cap is not None
        if not self._pacer.wait(timeout_s):
            return None
        ok, img = self._cap.read()
        read_ns, read_mono_ns = self.clock(), self.monotonic_ns()
        if not ok or img is None:
            self._cap.release()
            self._cap = None
            if self.is_file and self._count > 0:
                if self.loop:
                    return None  # reopen (rewind) on the next read
                self.state = CameraState.ENDED
                return None
            self.last_error = f"read from {self.target!r} failed"
            self._fail()
            return None
        self.failures = 0
        self.last_error = None
        self.state = CameraState.STREAMING
        self._count += 1
        stamp, src = self._stamp(read_ns, read_mono_ns)
        return Frame(np.asarray(img, dtype=np.uint8), stamp, f"{self._count:06d}", stamp_source=src)

    def _stamp(self, read_ns: int, read_mono_ns: int) -> tuple[int, StampSource]:
        t = self.timing
        if t.use_driver_timestamps and not self.is_file and self._cap is not None:
            try:
                pos = float(self._cap.get(cv2.CAP_PROP_POS_MSEC))
            except (cv2.error, TypeError, ValueError):
                pos = math.nan
            stamp = driver_stamp_ns(pos, read_ns, read_mono_ns, t.max_driver_age_s)
            if stamp is not None:
                self.driver_stamps += 1
                self.last_stamp_source = StampSource.DRIVER
                return stamp, StampSource.DRIVER
        self.read_time_stamps += 1
        self.last_stamp_source = StampSource.READ_TIME
        return read_ns - round(t.latency_s * 1e9), StampSource.READ_TIME

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None
        self.state = CameraState.ENDED

    def info(self) -> dict[str, Any]:
        return {
            "kind": "video" if self.is_file else "device",
            "target": str(self.target),
            "frames": self._count,
            "consecutive_failures": self.failures,
            "reconnect_attempts": self.reconnects,
            "retry_in_s": round(max(0.0, self._retry_at - time.monotonic()), 3) if self._cap is None else 0.0,
            "last_error": self.last_error,
            "stamp_source": None if self.last_stamp_source is None else self.last_stamp_source.value,
            "driver_stamps": self.driver_stamps,
            "read_time_stamps": self.read_time_stamps,
            "capture_latency_s": self.timing.latency_s,
        }


class LatestFrameSlot:
    """Newest-wins hand-over of frames from a callback thread to the detection thread.

    ``put`` never blocks (an unread frame is replaced and counted as dropped); ``read`` waits at most
    ``timeout_s`` for a frame.
    """

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._frame: Frame | None = None
        self.dropped = 0
        self.received = 0
        self.state = CameraState.WAITING

    def put(self, frame: Frame) -> None:
        with self._cond:
            if self._frame is not None:
                self.dropped += 1
            self._frame = frame
            self.received += 1
            self.state = CameraState.STREAMING
            self._cond.notify()

    def read(self, timeout_s: float) -> Frame | None:
        with self._cond:
            if self._frame is None:
                self._cond.wait(timeout_s)
            f, self._frame = self._frame, None
            return f

    def close(self) -> None:
        with self._cond:
            self._frame = None
            self.state = CameraState.ENDED
            self._cond.notify_all()

    def info(self) -> dict[str, Any]:
        return {"kind": "topic", "received": self.received, "dropped": self.dropped}


class FrameGrabber:
    """Reads a frame source in its own thread and keeps only its newest frame (newest wins).

    A consumer slower than the camera gets the latest frame each time it reads; the frames in between
    are dropped (counted in ``info()["dropped"]``), never queued, so a pose is never computed from a
    frame older than one processing time.

    Parameters
    ----------
    source : FrameSource
        Read only by this grabber's thread from now on.
    poll_s : float
        Longest blocking read of the source before the thread checks for ``close``, s.
    rate_window_s : float
        Window of the capture-rate estimate, s.
    """

    def __init__(self, source: FrameSource, poll_s: float = 0.1, rate_window_s: float = 3.0) -> None:
        self.source = source
        self.poll_s = poll_s
        self.slot = LatestFrameSlot()
        self.grabbed = 0
        self.last_error: str | None = None
        self._window_s = rate_window_s
        self._times: deque[float] = deque()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="overhead_tracker_grabber", daemon=True)
        self._thread.start()

    @property
    def state(self) -> CameraState:
        return self.source.state

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                f = self.source.read(self.poll_s)
            except TrackerError as ex:
                self.last_error = str(ex)
                time.sleep(self.poll_s)
                continue
            if f is None or self._stop.is_set():
                continue
            now = time.monotonic()
            with self._lock:
                self.grabbed += 1
                self._times.append(now)
            self.slot.put(f)

    def capture_rate_hz(self) -> float:
        """Frames grabbed per second over the last ``rate_window_s``."""
        now = time.monotonic()
        with self._lock:
            while self._times and now - self._times[0] > self._window_s:
                self._times.popleft()
            if len(self._times) < 2:
                return 0.0
            span = self._times[-1] - self._times[0]
            return (len(self._times) - 1) / span if span > 0 else 0.0

    def read(self, timeout_s: float) -> Frame | None:
        """The newest frame not read yet, waiting at most ``timeout_s``."""
        return self.slot.read(timeout_s)

    def close(self) -> None:
        """Stop the thread (waits for its current read) and close the source."""
        self._stop.set()
        self._thread.join(timeout=max(2.0, 4 * self.poll_s))
        self.source.close()
        self.slot.close()

    def info(self) -> dict[str, Any]:
        out = dict(self.source.info())
        out.update(
            {
                "grabbed": self.grabbed,
                "dropped": self.slot.dropped,
                "capture_rate_hz": round(self.capture_rate_hz(), 2),
            }
        )
        if self.last_error:
            out["grabber_error"] = self.last_error
        return out


@dataclass
class _Truth:
    stamp_ns: int
    x_m: float
    y_m: float
    theta_rad: float
    vx_mps: float = 0.0
    vy_mps: float = 0.0
    omega_radps: float = 0.0


class SyntheticCamera:
    """A camera that renders the robots' latest ground-truth poses through the camera model.

    ``update_truth`` (called from subscription callbacks) stores each robot's latest pose and a velocity
    from the previous one (for motion blur); ``read`` renders a frame as soon as a pose newer than the
    last frame's arrives (after ``settle_s``, so that the other robots' messages of the same simulator
    step come in too), at most ``rate_hz`` times per second; a stopped simulator gives no frames (and
    the tracker no stale poses). A frame is one instant, the newest stamp: it shows the
    robots whose pose is at most ``truth_timeout_s`` older than that, each moved on to that instant
    with its velocity (poses of one simulator step arrive one message at a time).

    Parameters
    ----------
    renderer : SceneRenderer
    effects : ImageEffects
        Blur, noise and lighting of every frame (jitter drawn per frame from the renderer's seed).
    rate_hz : float
        Largest frame rate, Hz.
    truth_timeout_s : float
        Robots whose pose is older than the newest by more than this are not drawn, s.
    settle_s : float
        Wait after the first new pose before rendering, s.
    """

    def __init__(
        self,
        renderer: SceneRenderer,
        effects: ImageEffects,
        rate_hz: float,
        truth_timeout_s: float = 0.5,
        settle_s: float = 0.003,
    ) -> None:
        if not rate_hz > 0:
            raise ConfigError(f"synthetic camera rate must be > 0 Hz, got {rate_hz!r}")
        self.renderer = renderer
        self.effects = effects
        self.truth_timeout_ns = int(truth_timeout_s * 1e9)
        self.period_s = 1.0 / rate_hz
        self.settle_s = settle_s
        self._next_s = 0.0
        self._lock = threading.Lock()
        self._new_truth = threading.Condition(self._lock)
        self._truth: dict[str, _Truth] = {}
        self._last_stamp_ns = -1
        self._count = 0
        self.state = CameraState.WAITING

    def update_truth(self, robot_id: str, stamp_ns: int, x_m: float, y_m: float, theta_rad: float) -> None:
        """Store a ground-truth pose (world frame, m, rad) stamped ``stamp_ns``; unknown ids are ignored."""
        if robot_id not in self.renderer.robots.ids:
            return
        with self._lock:
            old = self._truth.get(robot_id)
            t = _Truth(stamp_ns, x_m, y_m, theta_rad)
            if old is not None and stamp_ns > old.stamp_ns:
                dt = (stamp_ns - old.stamp_ns) * 1e-9
                if dt < 1.0:
                    t.vx_mps = (x_m - old.x_m) / dt
                    t.vy_mps = (y_m - old.y_m) / dt
                    dth = math.remainder(theta_rad - old.theta_rad, 2 * math.pi)
                    t.omega_radps = dth / dt
            if old is None or stamp_ns >= old.stamp_ns:
                self._truth[robot_id] = t
                if stamp_ns > self._last_stamp_ns:
                    self._new_truth.notify_all()

    def snapshot(self) -> tuple[int, dict[str, RobotState]] | None:
        """Newest stamp and the robots to draw, or None when nothing is newer than the last frame."""
        with self._lock:
            if not self._truth:
                return None
            newest = max(t.stamp_ns for t in self._truth.values())
            if newest <= self._last_stamp_ns:
                return None
            states = {}
            for rid, t in self._truth.items():
                lag_ns = newest - t.stamp_ns
                if lag_ns > self.truth_timeout_ns:
                    continue
                dt = lag_ns * 1e-9
                states[rid] = RobotState(
                    t.x_m + t.vx_mps * dt,
                    t.y_m + t.vy_mps * dt,
                    t.theta_rad + t.omega_radps * dt,
                    t.vx_mps,
                    t.vy_mps,
                    t.omega_radps,
                )
            self._last_stamp_ns = newest
            return newest, states

    def read(self, timeout_s: float) -> Frame | None:
        end = time.monotonic() + timeout_s
        with self._lock:
            while not any(t.stamp_ns > self._last_stamp_ns for t in self._truth.values()):
                left = end - time.monotonic()
                if left <= 0 or not self._new_truth.wait(left):
                    if self._count == 0:
                        self.state = CameraState.WAITING
                    return None
        time.sleep(max(self.settle_s, self._next_s - time.monotonic()))
        self._next_s = time.monotonic() + self.period_s
        snap = self.snapshot()
        if snap is None:
            if self._count == 0:
                self.state = CameraState.WAITING
            return None
        stamp, states = snap
        img = self.renderer.render(states, self.effects)
        self._count += 1
        self.state = CameraState.STREAMING
        return Frame(img, stamp, f"{self._count:06d}", truth=states, stamp_source=StampSource.GROUND_TRUTH)

    def close(self) -> None:
        self.state = CameraState.ENDED

    def info(self) -> dict[str, Any]:
        with self._lock:
            return {"kind": "synthetic", "frames": self._count, "robots_with_truth": sorted(self._truth)}
