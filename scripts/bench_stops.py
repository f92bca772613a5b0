"""Stop latencies and travel on the simulated lab: what happens to the robots when something stops.

Each run starts the simulated lab as ``docs/lab_setup.md`` says (``formation-sim-node``,
``formation-planner``, one ``jetbot-driver`` per robot; seed scenario 4, three robots; drivers and
simulator on ``TwistStamped`` so that commands carry the drivers' own stamps) in its own DDS domain,
sends the scenario's goal, waits until every robot drives, then makes one event happen:

``driver_frozen``
    ``kill -STOP`` of jetbot1's driver (its commands stop; the simulated motors node times out).
``driver_killed``
    ``kill -9`` of jetbot1's driver.
``estop_planner_alive``
    ``/formation/estop`` true from a publisher that was already running (as an operator's console).
``estop_planner_dead``
    ``kill -9`` of the planner, then 0.3 s later (the robots still driving on their last plans) the
    e-stop.
``planner_sigint``
    Ctrl-C (SIGINT) of the planner: it sends its stop plans, then exits.
``estop_cli``
    ``formation-estop --once`` started at the event: end to end from the command line (Python start-up
    and DDS discovery of a new process included), the planner alive.
``estop_console``
    Enter pressed in a ``formation-estop --console`` started with the lab (what an operator's station
    runs), the planner alive.

Figures per robot affected, from the event (ROS time, the same clock on one machine): ``cmd_zero_s``
(commands zero for good, by the drivers' stamps: none for a frozen or dead driver), ``stop_s`` (the
true pose still: < 2 mm over 0.2 s, by the simulator's 30 Hz stamps) and ``travel_m`` (true distance
travelled after the event). The targets: every robot's commands zero <= 0.2 s after the e-stop (the
planner alive or dead); a frozen or killed driver's robot still within 0.35 s, <= 0.1 m.

Usage::

    python scripts/bench_stops.py                      # every event once
    python scripts/bench_stops.py --repeats 3 --json out/stops.json
    python scripts/bench_stops.py --events estop_planner_alive,estop_planner_dead

Timing figures taken while other work loads the machine are noisy (a loaded 2-core machine delays
every process); the script prints the load average with them.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from formation_msgs_py import names
from formation_msgs_py.convert import stamp_to_seconds
from formation_msgs_py.status import PlannerState, PlannerStatus
from formation_planner.processes import ChildSpec, ProcessSupervisor, RestartMode, RestartPolicy
from formation_planner.ros.demo import demo_domain_id
from formation_planner.ros.goals import scenario_goal
from formation_planner.ros.lab_config import script as _script
from formation_planner.ros.settings import REPO_ROOT
from formation_planner.ros.stops import commands_zero_after, motion_stop
from formation_planner.scenario import load_scenario

EVENTS = (
    "driver_frozen",
    "driver_killed",
    "estop_planner_alive",
    "estop_planner_dead",
    "planner_sigint",
    "estop_cli",
    "estop_console",
)
STAMPED = ["-p", "cmd_vel_stamped:=true"]


class Probe:
    """The bench's node: records commands and ground truth, publishes the goal and the e-stop."""

    def __init__(self, ids: list[str]) -> None:
        import rclpy
        from geometry_msgs.msg import PoseStamped, TwistStamped
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import Bool, String

        from formation_msgs_py.qos import profile

        self.rclpy = rclpy
        rclpy.init()
        self.node = rclpy.create_node("bench_stops")
        self.lock = threading.Lock()
        self.cmds: dict[str, list[tuple[float, bool]]] = {r: [] for r in ids}
        self.truth: dict[str, list[tuple[float, float, float]]] = {r: [] for r in ids}
        self.status: PlannerStatus | None = None
        for r in ids:
            self.node.create_subscription(
                TwistStamped,
                names.cmd_vel_topic(r),
                lambda m, r=r: self._on_cmd(r, m),
                profile(names.subscription_qos(names.CMD_QOS)),
            )
            self.node.create_subscription(
                PoseStamped,
                names.ground_truth_topic(r),
                lambda m, r=r: self._on_truth(r, m),
                profile(names.subscription_qos(names.GROUND_TRUTH_QOS)),
            )
        self.node.create_subscription(
            String, names.STATUS_TOPIC, self._on_status, profile(names.subscription_qos(names.STATUS_QOS))
        )
        self.goal_pub = self.node.create_publisher(String, names.GOAL_TOPIC, profile(names.GOAL_QOS))
        self.estop_pub = self.node.create_publisher(Bool, names.ESTOP_TOPIC, profile(names.ESTOP_QOS))
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def now(self) -> float:
        return float(self.node.get_clock().now().nanoseconds) * 1e-9

    def _on_cmd(self, rid: str, m: Any) -> None:
        moving = abs(m.twist.linear.x) > 1e-3 or abs(m.twist.angular.z) > 1e-3
        with self.lock:
            self.cmds[rid].append((stamp_to_seconds(m.header.stamp), moving))

    def _on_truth(self, rid: str, m: Any) -> None:
        with self.lock:
            self.truth[rid].append((stamp_to_seconds(m.header.stamp), m.pose.position.x, m.pose.position.y))

    def _on_status(self, m: Any) -> None:
        try:
            st = PlannerStatus.from_json(m.data)
        except (ValueError, KeyError):
            return
        with self.lock:
            self.status = st

    def moving_since(self, rid: str, t: float) -> bool:
        with self.lock:
            return any(s >= t and mv for s, mv in self.cmds[rid])

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=2.0)
        self.thread.join(timeout=3.0)
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def wait(pred: Any, timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return
        time.sleep(0.05)
    raise RuntimeError(f"timed out after {timeout:g} s waiting for {what}")


def one_run(event: str, scen_path: Path, work: Path, k: int) -> list[dict[str, Any]]:
    """Start a lab, make ``event`` happen, return one figures row per robot affected."""
    from std_msgs.msg import Bool, String

    scen = load_scenario(scen_path)
    ids = list(scen.ids)
    run_dir = work / f"{event}_{k}"
    run_dir.mkdir(parents=True)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    env["ROS_DOMAIN_ID"] = str(demo_domain_id(os.getpid() + 7 * k, os.environ.get("ROS_DOMAIN_ID")))
    env["XDG_STATE_HOME"] = str(run_dir / "state")
    os.environ.update({k2: env[k2] for k2 in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    launcher = ProcessSupervisor(run_dir, env)  # no restarts: the events are what is measured
    once = RestartPolicy(mode=RestartMode.NEVER)

    def start(name: str, cmd: list[str]) -> None:
        launcher.start_all([ChildSpec(name, cmd, restart=once, required=False)])

    start("sim", [*_script("formation-sim-node", "formation_planner.ros.sim_node"), "--ros-args",
                  "-p", f"scenario_file:={scen_path}", *STAMPED])  # fmt: skip
    planner = _script("formation-planner", "formation_planner.ros.planner_node")
    start("planner", [*planner, "--ros-args", "-p", f"scenario_file:={scen_path}"])
    for r in ids:
        start(f"driver_{r}", [*_script("jetbot-driver", "jetbot_driver.cli"), "--ros-args",
                              "-r", f"__ns:=/{r}", *STAMPED])  # fmt: skip
    console = None
    if event == "estop_console":
        import subprocess

        cmd = [*_script("formation-estop", "formation_planner.ros.estop_cli"), "--console", "--timeout", "30"]
        console = subprocess.Popen(
            cmd, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
    probe = Probe(ids)
    procs = {n: c.proc for n, c in launcher.children.items()}
    try:
        if console is not None:
            assert console.stdout is not None
            line = console.stdout.readline()
            if "ready" not in line:
                raise RuntimeError(f"formation-estop --console did not start: {line!r}")
        wait(
            lambda: probe.status is not None and probe.status.state is PlannerState.WAITING_FOR_GOAL,
            60,
            "the lab",
        )
        wait(lambda: probe.goal_pub.get_subscription_count() > 0, 20, "the planner's goal subscription")
        wait(lambda: probe.estop_pub.get_subscription_count() >= len(ids) + 2, 20, "every e-stop subscriber")
        probe.estop_pub.publish(Bool(data=False))
        probe.goal_pub.publish(String(data=scenario_goal(scen, f"bench-{k}").to_json()))
        t_goal = probe.now()
        wait(lambda: all(probe.moving_since(r, t_goal + 2.0) for r in ids), 30, "every robot driving for 2 s")
        affected = ids
        t_ev = probe.now()
        if event in ("driver_frozen", "driver_killed"):
            affected = [ids[0]]
            os.kill(
                procs[f"driver_{ids[0]}"].pid, signal.SIGSTOP if event == "driver_frozen" else signal.SIGKILL
            )
        elif event == "estop_planner_alive":
            probe.estop_pub.publish(Bool(data=True))
        elif event == "estop_planner_dead":
            os.kill(procs["planner"].pid, signal.SIGKILL)
            time.sleep(0.3)
            t_ev = probe.now()
            probe.estop_pub.publish(Bool(data=True))
        elif event == "planner_sigint":
            os.kill(procs["planner"].pid, signal.SIGINT)
        elif event == "estop_cli":
            cli = [*_script("formation-estop", "formation_planner.ros.estop_cli"), "--once"]
            start("estop", cli)
        elif event == "estop_console":
            assert console is not None and console.stdin is not None
            console.stdin.write("\n")
            console.stdin.flush()
        time.sleep(2.5 if event != "estop_cli" else 6.0)
        rows = []
        with probe.lock:
            cmds = {r: list(probe.cmds[r]) for r in affected}
            truth = {r: list(probe.truth[r]) for r in affected}
        for r in affected:
            stop, travel = motion_stop([s for s, _, _ in truth[r]], [(x, y) for _, x, y in truth[r]], t_ev)
            zero = None
            if event not in ("driver_frozen", "driver_killed"):
                zero = commands_zero_after([s for s, _ in cmds[r]], [m for _, m in cmds[r]], t_ev)
            rows.append({"event": event, "run": k, "robot": r, "cmd_zero_s": zero, "stop_s": stop,
                         "travel_m": None if math.isnan(travel) else round(travel, 4)})  # fmt: skip
        if event == "driver_frozen":
            os.kill(procs[f"driver_{ids[0]}"].pid, signal.SIGCONT)
        return rows
    finally:
        if console is not None:
            if console.stdin is not None:
                console.stdin.close()
            try:
                console.wait(timeout=10)
            except Exception:
                console.kill()
        probe.close()
        launcher.close()


def fmt(v: float | None, unit: str) -> str:
    return "   -   " if v is None else f"{v:6.3f} {unit}"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default=str(REPO_ROOT / "config" / "scenarios" / "seed_4.yaml"))
    p.add_argument("--events", default=",".join(EVENTS), help=f"comma-separated, of {', '.join(EVENTS)}")
    p.add_argument("--repeats", type=int, default=1)
    p.add_argument("--json", help="write every row to this file")
    args = p.parse_args(argv)
    events = [e.strip() for e in args.events.split(",") if e.strip()]
    bad = [e for e in events if e not in EVENTS]
    if bad or args.repeats < 1:
        print(
            f"bench_stops: error: unknown events {bad} (of {list(EVENTS)}) or --repeats < 1", file=sys.stderr
        )
        return 2
    rows: list[dict[str, Any]] = []
    keep = os.environ.get("BENCH_STOPS_KEEP")  # a directory: keep the runs' logs there
    with tempfile.TemporaryDirectory(prefix="bench-stops-") as tmp:
        work = keep or tmp
        for k in range(args.repeats):
            for ev in events:
                load = os.getloadavg()[0]
                try:
                    got = one_run(ev, Path(args.scenario), Path(work), len(rows) + k)
                except RuntimeError as ex:
                    print(f"{ev} run {k}: FAILED: {ex}", flush=True)
                    continue
                for r in got:
                    r["load1"] = round(load, 2)
                    rows.append(r)
                    print(f"{ev:20s} run {k} {r['robot']}: commands zero {fmt(r['cmd_zero_s'], 's')}  still "
                          f"{fmt(r['stop_s'], 's')}  travel {fmt(r['travel_m'], 'm')}  (load {load:.1f})",
                          flush=True)  # fmt: skip
    print("\nworst per event (over robots and runs):")
    for ev in events:
        sel = [r for r in rows if r["event"] == ev]
        if not sel:
            continue

        def worst(key: str, sel: list[dict[str, Any]] = sel) -> float | None:
            vals = [r[key] for r in sel if r[key] is not None]
            return max(vals) if vals else None

        never = sum(1 for r in sel if r["stop_s"] is None)
        note = f", {never} never still" if never else ""
        print(f"  {ev:20s} commands zero {fmt(worst('cmd_zero_s'), 's')}  still {fmt(worst('stop_s'), 's')}  "
              f"travel {fmt(worst('travel_m'), 'm')}  ({len(sel)} robot runs{note})")  # fmt: skip
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
