"""Fixtures of the ROS tests: an isolated DDS domain, node processes that are always stopped, and an
in-process probe node.

Isolation: every process started here gets ``ROS_DOMAIN_ID`` = ``pid % 90 + 5`` of the pytest process
(distinct between concurrent test sessions) and ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` in its
environment, and every in-process context starts in that domain on localhost, whatever the calling
shell has set (a lab's domain is never touched). Processes start in their own sessions; teardown sends
SIGINT to each process group, then SIGKILL, and checks that no group member is left.

State files: a planner keeps its last goal under ``$XDG_STATE_HOME`` (``goal_state_file: auto``); every
process started here gets its own (under its test's log directory) and every test its own for
in-process nodes, so no test resumes another's goal and none touches the user's ``~/.local/state``.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from formation_planner.ros.demo import die_with_parent

REPO = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
SEED4 = REPO / "config" / "scenarios" / "seed_4.yaml"
DOMAIN_ID = os.getpid() % 90 + 5


def ros_env(**extra: str) -> dict[str, str]:
    env = dict(os.environ)
    env.update(
        ROS_DOMAIN_ID=str(DOMAIN_ID),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        PYTHONUNBUFFERED="1",
        MPLBACKEND="Agg",
    )
    env.update(extra)
    return env


def script(name: str) -> str:
    path = BIN / name
    assert path.exists(), f"{name} is not installed in {BIN}: pip install -e '.[all,test]'"
    return str(path)


def group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class Procs:
    """Node processes of one test (or module), each in its own process group, logs in ``log_dir``."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self._logs: dict[str, Any] = {}

    def start(self, name: str, cmd: list[str], **env: str) -> subprocess.Popen[bytes]:
        log = (self.log_dir / f"{name}.log").open("wb")
        env.setdefault("XDG_STATE_HOME", str(self.log_dir / "state"))
        p = subprocess.Popen(
            cmd,
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=ros_env(**env),
            cwd=REPO,
            start_new_session=True,
            preexec_fn=die_with_parent,  # a killed test run leaves no node behind
        )
        self.procs[name] = p
        self._logs[name] = log
        return p

    def log(self, name: str) -> str:
        return (self.log_dir / f"{name}.log").read_text(errors="replace")

    def send_signal(self, name: str, sig: int) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.procs[name].pid, sig)

    def stop(self, name: str, sig: int = signal.SIGINT, timeout: float = 10.0) -> int | None:
        p = self.procs[name]
        self.send_signal(name, sig)
        try:
            return p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.send_signal(name, signal.SIGKILL)
            p.wait(timeout=5.0)
            return None

    def stop_all(self) -> None:
        for name, p in self.procs.items():
            if p.poll() is None:
                self.send_signal(name, signal.SIGINT)
        end = time.monotonic() + 8.0
        for p in self.procs.values():
            with contextlib.suppress(subprocess.TimeoutExpired):
                p.wait(timeout=max(0.1, end - time.monotonic()))
        for name, p in self.procs.items():
            self.send_signal(name, signal.SIGKILL)
            if p.poll() is None:
                p.wait(timeout=5.0)
            self._logs[name].close()
        time.sleep(0.1)
        left = [n for n, p in self.procs.items() if group_alive(p.pid)]
        assert not left, f"processes left running: {left}"


@pytest.fixture(autouse=True)
def _own_state_home(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """In-process nodes of this test keep their state files in the test's directory."""
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state_in_process"))


@pytest.fixture
def procs(tmp_path: Path) -> Iterator[Procs]:
    p = Procs(tmp_path)
    try:
        yield p
    finally:
        p.stop_all()


@pytest.fixture(scope="module")
def module_procs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Procs]:
    p = Procs(tmp_path_factory.mktemp("procs"))
    try:
        yield p
    finally:
        p.stop_all()


class Probe:
    """An rclpy node in its own context (this test's domain), spun on a background thread."""

    def __init__(self, name: str = "test_probe") -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import MultiThreadedExecutor

        self.ctx = Context()
        saved = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE")
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"  # read by rcl when the context starts
        try:
            rclpy.init(context=self.ctx, domain_id=DOMAIN_ID)
        finally:
            if saved is None:
                os.environ.pop("ROS_AUTOMATIC_DISCOVERY_RANGE", None)
            else:
                os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = saved
        self.node = rclpy.create_node(name, context=self.ctx)
        self.executor = MultiThreadedExecutor(num_threads=2, context=self.ctx)
        self.executor.add_node(self.node)
        self.lock = threading.Lock()
        self._thread = threading.Thread(target=self.executor.spin, daemon=True)
        self._thread.start()

    def now(self) -> float:
        return float(self.node.get_clock().now().nanoseconds) * 1e-9

    def qos(self, settings: Any, subscriber: bool = True) -> Any:
        from formation_msgs_py import names
        from formation_msgs_py.qos import profile

        return profile(names.subscription_qos(settings) if subscriber else settings)

    def collect(self, msg_type: Any, topic: str, settings: Any) -> list[tuple[float, Any]]:
        """Messages received on ``topic`` as ``(monotonic arrival time, message)``, appended live."""
        out: list[tuple[float, Any]] = []

        def cb(msg: Any) -> None:
            with self.lock:
                out.append((time.monotonic(), msg))

        self.node.create_subscription(msg_type, topic, cb, self.qos(settings))
        return out

    def publisher(self, msg_type: Any, topic: str, settings: Any) -> Any:
        return self.node.create_publisher(msg_type, topic, self.qos(settings, subscriber=False))

    def add(self, node: Any) -> None:
        self.executor.add_node(node)

    def close(self) -> None:
        import rclpy

        self.executor.shutdown(timeout_sec=2.0)
        self._thread.join(timeout=3.0)
        for n in list(self.executor.get_nodes()):
            with contextlib.suppress(Exception):
                n.destroy_node()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


@pytest.fixture
def probe() -> Iterator[Probe]:
    p = Probe()
    try:
        yield p
    finally:
        p.close()


@pytest.fixture(scope="module")
def module_probe() -> Iterator[Probe]:
    p = Probe("test_module_probe")
    try:
        yield p
    finally:
        p.close()


def wait_until(pred: Callable[[], Any], timeout: float, what: str, period: float = 0.02) -> Any:
    """Poll ``pred`` until it returns something truthy (returned), else fail naming ``what``."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = pred()
        if v:
            return v
        time.sleep(period)
    pytest.fail(f"timed out after {timeout:g} s waiting for {what}")
