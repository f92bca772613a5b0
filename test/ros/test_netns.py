"""The multi-machine set-up on separate network stacks: Linux network namespaces made by the test.

Topology: the planner in namespace ``base`` (10.77.0.1); each robot in its own namespace (10.77.0.11..13)
with its three processes, ``formation-sim-node`` for that robot alone (its motion and its camera pose),
``jetbot-driver`` and ``jetbot-motors``; every namespace joined by a veth pair to one bridge (in its own
namespace). The bridge floods no multicast (``mcast_flood off`` on every port, no querier: what a Wi-Fi
access point that drops multicast does), so DDS discovery works only through ``ROS_STATIC_PEERS`` (the
first check proves it: without them, two namespaces never hear each other). Fast DDS is limited to UDPv4
(``FASTDDS_BUILTIN_TRANSPORTS``): namespaces share the host's ``/dev/shm``, and its shared-memory
transport would otherwise carry data past a cut link (separate machines have no such path).

Then seed scenario 4: the goal is sent from the base, and once the robots drive, jetbot3's link goes
down (``ip link set down``): the planner loses its poses and holds every other robot (status
``holding``, jetbot3 stale), jetbot3's driver loses its plans and stops (``plan_stale``: its own
camera pose is local here), so the simulated jetbot3 is still; the link comes back, the planner
resumes and every robot reaches its goal. Judged from the poses, ground truth and commands two
watchers receive (one in ``base``, one in jetbot3's namespace).

Skipped, saying why, only where network namespaces cannot be made (not root, no ``ip``); every namespace
and process is removed at the end, a failure included.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from formation_planner.geometry import signed_distance
from formation_planner.scenario import load_scenario

from .conftest import REPO, SEED4, Procs, ros_env, script, wait_until

pytestmark = [pytest.mark.ros, pytest.mark.slow]

pytest.importorskip("rclpy")

IP = shutil.which("ip") or "/usr/sbin/ip"
PREFIX = f"fl{os.getpid() % 100000}"
SUBNET = "10.77.0"
BASE_ADDR = f"{SUBNET}.1"
MONITOR = str(Path(__file__).with_name("netns_monitor.py"))


def ip(*args: str, ns: str | None = None, check: bool = True) -> subprocess.CompletedProcess[str]:
    cmd = [IP, *(["netns", "exec", ns, IP] if ns else []), *args]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=30)
    if check and r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: {r.stderr.strip()}")
    return r


def namespaces_or_skip() -> None:
    """Skip (with the reason) unless a network namespace can be made and removed here."""
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root (CI runs as root); not run here")
    if not os.path.exists(IP):
        pytest.skip("the 'ip' command (iproute2) is not installed")
    r = subprocess.run([IP, "netns", "add", f"{PREFIX}probe"], capture_output=True, text=True, timeout=30)
    if r.returncode != 0:
        pytest.skip(f"cannot make a network namespace here: {r.stderr.strip()}")
    subprocess.run([IP, "netns", "del", f"{PREFIX}probe"], capture_output=True, timeout=30)


class Net:
    """The namespaces, the bridge and the veth pairs of one test (removed by :meth:`remove`)."""

    def __init__(self, hosts: dict[str, str]) -> None:
        self.hosts = hosts  # short name -> address
        self.made: list[str] = []
        self.switch = f"{PREFIX}sw"

    def ns(self, host: str) -> str:
        return f"{PREFIX}{host}"

    def port(self, host: str) -> str:
        return f"{PREFIX}{host}p"[:15]  # the bridge side of the host's veth pair

    def make(self) -> None:
        ip("netns", "add", self.switch)
        self.made.append(self.switch)
        ip(
            "link",
            "add",
            "br0",
            "type",
            "bridge",
            "mcast_snooping",
            "1",
            "mcast_querier",
            "0",
            ns=self.switch,
        )
        ip("link", "set", "br0", "up", ns=self.switch)
        for host, addr in self.hosts.items():
            ns = self.ns(host)
            ip("netns", "add", ns)
            self.made.append(ns)
            dev = f"{PREFIX}{host}e"[:15]
            ip(
                "link",
                "add",
                dev,
                "netns",
                ns,
                "type",
                "veth",
                "peer",
                "name",
                self.port(host),
                "netns",
                self.switch,
            )
            ip("link", "set", self.port(host), "master", "br0", ns=self.switch)
            # no multicast crosses the bridge: unknown groups are not flooded, and there is no querier
            subprocess.run(
                [
                    IP,
                    "netns",
                    "exec",
                    self.switch,
                    "bridge",
                    "link",
                    "set",
                    "dev",
                    self.port(host),
                    "mcast_flood",
                    "off",
                ],
                check=True,
                capture_output=True,
                timeout=30,
            )
            ip("link", "set", self.port(host), "up", ns=self.switch)
            ip("link", "set", "lo", "up", ns=ns)
            ip("addr", "add", f"{addr}/24", "dev", dev, ns=ns)
            ip("link", "set", dev, "up", ns=ns)

    def link(self, host: str, up: bool) -> None:
        ip("link", "set", self.port(host), "up" if up else "down", ns=self.switch)

    def remove(self) -> list[str]:
        left = []
        for ns in reversed(self.made):
            ip("netns", "del", ns, check=False)
        listed = subprocess.run([IP, "netns", "list"], capture_output=True, text=True, timeout=30).stdout
        left = [ln.split()[0] for ln in listed.splitlines() if ln.startswith(PREFIX)]
        return left


class Watcher:
    """A netns_monitor.py process in a namespace; its JSON lines collected on a thread."""

    def __init__(self, procs: Procs, name: str, ns: str, env: dict[str, str], args: list[str]) -> None:
        self.lines: list[dict[str, Any]] = []
        self.lock = threading.Lock()
        log = (procs.log_dir / f"{name}.log").open("wb")
        self.proc = subprocess.Popen(
            [IP, "netns", "exec", ns, sys.executable, MONITOR, *args],
            stdout=subprocess.PIPE,
            stderr=log,
            env=env,
            cwd=REPO,
            text=True,
            start_new_session=True,
        )
        procs.procs[name] = self.proc  # stopped (and checked) with the others
        procs._logs[name] = log  # closed by Procs.stop_all
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            with contextlib.suppress(ValueError):
                d = json.loads(line)
                with self.lock:
                    self.lines.append(d)

    def of(self, kind: str, robot: str | None = None, after: float = -1e18) -> list[dict[str, Any]]:
        with self.lock:
            return [
                d
                for d in self.lines
                if d["k"] == kind and d["t"] >= after and (robot is None or d["r"] == robot)
            ]

    def status(self) -> dict[str, Any] | None:
        s = self.of("status")
        return s[-1] if s else None


@pytest.fixture
def lab_net(procs: Procs) -> Iterator[tuple[Net, Procs]]:
    namespaces_or_skip()
    scen = load_scenario(SEED4)
    hosts = {"base": BASE_ADDR} | {f"r{k + 1}": f"{SUBNET}.{11 + k}" for k in range(len(scen.ids))}
    net = Net(hosts)
    try:
        net.make()
        yield net, procs
    finally:
        procs.stop_all()  # every process first (they hold the namespaces' sockets), then the namespaces
        left = net.remove()
        assert not left, f"network namespaces left: {left}"


def test_static_peers_discovery_across_namespaces_stops_a_cut_off_robot_and_the_others_hold(
    lab_net, tmp_path
):
    net, procs = lab_net
    scen = load_scenario(SEED4)
    ids = list(scen.ids)
    peers = ";".join(net.hosts.values())
    net_env = {
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
        "ROS_STATIC_PEERS": peers,
        "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4",
    }
    # 1. multicast is off: without static peers two namespaces never discover each other
    quiet = ros_env(ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET", FASTDDS_BUILTIN_TRANSPORTS="UDPv4")
    quiet.pop("ROS_STATIC_PEERS", None)
    talk = subprocess.Popen(
        [IP, "netns", "exec", net.ns("r1"), sys.executable, MONITOR, "chat", "talk", "10"],
        env=quiet, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        heard = subprocess.run(
            [IP, "netns", "exec", net.ns("base"), sys.executable, MONITOR, "chat", "listen", "8"],
            env=quiet, cwd=REPO, capture_output=True, text=True, timeout=60,
        )  # fmt: skip
    finally:
        talk.kill()
        talk.wait(timeout=10)
    assert "heard" not in heard.stdout, "discovery worked without static peers: multicast is not off"

    # 2. the stack, each part in its namespace, discovering the others through ROS_STATIC_PEERS
    def start(name: str, host: str, cmd: list[str]) -> None:
        procs.start(name, [IP, "netns", "exec", net.ns(host), *cmd], **net_env)

    start("planner", "base", [script("formation-planner"), "--ros-args", "-p", f"scenario_file:={SEED4}",
                              "-p", "restore_goal:=false"])  # fmt: skip
    for k, rid in enumerate(ids):
        host = f"r{k + 1}"
        start(f"sim_{rid}", host, [script("formation-sim-node"), "--ros-args",
                                   "-r", f"__node:=formation_sim_{rid}",
                                   "-p", f"scenario_file:={SEED4}", "-p", f"robots:=[{rid}]"])  # fmt: skip
        start(f"driver_{rid}", host, [script("jetbot-driver"), "--ros-args", "-r", f"__ns:=/{rid}"])
        start(f"motors_{rid}", host, [script("jetbot-motors"), "--ros-args", "-r", f"__ns:=/{rid}"])
    env = ros_env(**net_env, XDG_STATE_HOME=str(tmp_path / "state"))
    base = Watcher(procs, "watch_base", net.ns("base"), env, ["watch", *ids])
    cut = ids[-1]
    local = Watcher(procs, "watch_cut", net.ns(f"r{len(ids)}"), env, ["watch", cut])
    t_begin = time.monotonic()
    wait_until(
        lambda: (base.status() or {}).get("state") == "waiting_for_goal", 180.0, "the planner with every pose"
    )
    t_ready = time.monotonic()
    goal = subprocess.run(
        [IP, "netns", "exec", net.ns("base"), script("formation-goal"), "--scenario", str(SEED4),
         "--id", "net", "--timeout", "60"],
        env=env, cwd=REPO, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert goal.returncode == 0, goal.stdout + goal.stderr

    def xy(w: Watcher, kind: str, rid: str, after: float = -1e18) -> np.ndarray:
        return np.array([[d["s"], d["x"], d["y"]] for d in w.of(kind, rid, after)]).reshape(-1, 3)

    start_xy = {rid: xy(base, "pose", rid)[-1, 1:] for rid in ids}
    wait_until(
        lambda: all(np.linalg.norm(xy(base, "pose", r)[-1, 1:] - start_xy[r]) > 1.0 for r in ids),
        90.0,
        "every robot 1 m on its way",
    )

    # 3. cut jetbot3's link while everybody drives
    net.link(f"r{len(ids)}", up=False)
    t_cut = time.monotonic()
    held = wait_until(
        lambda: next(
            (
                s
                for s in base.of("status", after=t_cut)
                if s["state"] == "holding" and cut in (s["stale"] or [])
            ),
            None,
        ),
        5.0,
        f"the planner holding with {cut} stale",
    )
    assert held["stale"] == [cut]
    stopped = wait_until(
        lambda: next((d for d in local.of("driver", cut, t_cut) if d["reason"] == "plan_stale"), None),
        5.0,
        f"{cut}'s driver stopping without plans",
    )
    time.sleep(2.0)
    t_check = time.monotonic()
    time.sleep(1.5)
    # nothing of jetbot3 reaches the base after the cut (the link carries everything)
    assert not base.of("pose", cut, t_cut + 0.5), f"{cut}'s poses crossed a link that is down"
    # jetbot3 is still (its ground truth, next to it) and its last commands are zero
    truth = xy(local, "truth", cut, t_check)
    assert len(truth) >= 5 and np.ptp(truth[:, 1:], axis=0).max() < 0.005, "the cut-off robot still moves"
    assert all(d["v"] == 0.0 and d["w"] == 0.0 for d in local.of("cmd", cut, t_check))
    # the others hold: their poses (over the network) are still; their drivers follow hold plans
    for rid in ids[:-1]:
        p = xy(base, "pose", rid, t_check)
        assert len(p) >= 5 and np.ptp(p[:, 1:], axis=0).max() < 0.02, f"{rid} did not hold"
    assert stopped["state"] == "stopped"

    # 4. the link comes back: planning resumes and every robot reaches its goal
    net.link(f"r{len(ids)}", up=True)
    t_up = time.monotonic()
    wait_until(
        lambda: any(s["state"] == "planning" for s in base.of("status", after=t_up)), 30.0, "planning again"
    )
    wait_until(
        lambda: (base.status() or {}).get("state") == "goal_reached" and base.status()["goal_id"] == "net",
        150.0,
        "the goal reached",
    )
    time.sleep(0.5)
    for rob in scen.robots:
        p = xy(base, "pose", rob.id)
        assert np.linalg.norm(p[-1, 1:] - np.array(rob.goal)) < 0.05, f"{rob.id} ended at {p[-1, 1:]}"
        clear = min(float(signed_distance(p[:, 1:], o).min()) for o in scen.obstacles) - rob.radius
        assert clear > -0.002, f"{rob.id} entered an obstacle by {-clear * 1000:.1f} mm"
    tracks = {r: xy(base, "pose", r) for r in ids}
    t0 = max(v[0, 0] for v in tracks.values())
    t1 = min(v[-1, 0] for v in tracks.values())
    grid = np.arange(t0, t1, 0.05)
    pos = {
        r: np.stack([np.interp(grid, v[:, 0], v[:, 1]), np.interp(grid, v[:, 0], v[:, 2])], 1)
        for r, v in tracks.items()
    }
    dmin = min(
        float(np.linalg.norm(pos[a] - pos[b], axis=1).min()) for i, a in enumerate(ids) for b in ids[i + 1 :]
    )
    assert dmin >= scen.d_min - 0.005, f"robots came within {dmin:.3f} m"
    print(
        f"netns: every pose at the planner {t_ready - t_begin:.1f} s after the starts; after the cut: "
        f"holding {held['t'] - t_cut:.2f} s, {cut} plan_stale {stopped['t'] - t_cut:.2f} s; "
        f"goal reached {time.monotonic() - t_up:.1f} s after the link came back; closest pair {dmin:.3f} m"
    )
