"""Update rate and latency of the live web view on the simulated lab (separate processes).

Usage::

    python scripts/bench_webview.py [--scenario config/scenarios/seed_4.yaml] [--seconds 20] [--rate 20]
                                    [--json out.json]

Starts, in an isolated DDS domain on this machine (as ``formation-demo`` does): ``formation-sim-node``
(30 Hz poses stamped at capture), ``formation-planner`` with the scenario's goals in force, one
``jetbot-driver`` per robot (so the robots move), and ``formation-webview`` on a free port; then a
Foxglove WebSocket client (:func:`formation_planner.webview_probe.collect`) listens for ``--seconds``
and the script prints the update rate and two latencies, both on this machine's clock: **pose**
(a robot entity's stamp, the pose's capture time, to its first arrival at the client: DDS, the
bridge's tick wait, encoding and the WebSocket) and **update** (the bridge's log time to arrival).
Every process is stopped at the end (SIGINT, then SIGKILL).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import socket
import sys
import tempfile
import time
from pathlib import Path

from formation_planner.ros.demo import Launcher, _script, ros_environment
from formation_planner.scenario import load_scenario
from formation_planner.webview_probe import collect, summarise


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="config/scenarios/seed_4.yaml")
    p.add_argument("--seconds", type=float, default=20.0)
    p.add_argument("--rate", type=float, default=20.0, help="the bridge's rate_hz")
    p.add_argument("--json", help="write the figures here")
    args = p.parse_args()
    scen_path = Path(args.scenario).resolve()
    scen = load_scenario(scen_path)
    env = ros_environment(None)
    port = free_port()
    logs = Path(tempfile.mkdtemp(prefix="bench_webview_"))
    launcher = Launcher(logs, env)
    try:
        launcher.start(
            "sim",
            [
                *_script("formation-sim-node", "formation_planner.ros.sim_node"),
                "--ros-args",
                "-p",
                f"scenario_file:={scen_path}",
            ],
        )
        launcher.start(
            "planner",
            [
                *_script("formation-planner", "formation_planner.ros.planner_node"),
                "--ros-args",
                "-p",
                f"scenario_file:={scen_path}",
                "-p",
                "use_scenario_goals:=true",
            ],
        )
        for rid in scen.ids:
            launcher.start(
                f"driver_{rid}",
                [*_script("jetbot-driver", "jetbot_driver.cli"), "--ros-args", "-r", f"__ns:=/{rid}"],
            )
        launcher.start(
            "webview",
            [
                *_script("formation-webview", "formation_planner.ros.webview"),
                "--ros-args",
                "-p",
                "host:=127.0.0.1",
                "-p",
                f"port:={port}",
                "-p",
                f"rate_hz:={args.rate}",
            ],
        )
        url = f"ws://127.0.0.1:{port}"
        end = time.monotonic() + 60.0
        while True:  # until the bridge shows every robot
            try:
                rec = asyncio.run(collect(url, seconds=1.0, min_scenes=1))
                from formation_planner.webview_probe import robots_in

                if rec.scenes and set(robots_in(rec.scenes[-1][2])) >= set(scen.ids):
                    break
            except OSError:
                pass
            if time.monotonic() > end or launcher.dead():
                print(f"the stack did not come up; logs in {logs}", file=sys.stderr)
                return 3
            time.sleep(0.5)
        rec = asyncio.run(collect(url, seconds=args.seconds))
    finally:
        codes = launcher.stop_all()
    s = summarise(rec)
    s.pop("entities", None)
    s["bridge_rate_hz"] = args.rate
    s["scenario"] = scen.name
    s["process_exit_codes"] = codes
    print(json.dumps(s, indent=1))
    if args.json:
        Path(args.json).write_text(json.dumps(s, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
