"""``formation-demo --scenario FILE --out DIR``: the whole stack on simulated JetBots, as separate processes.

Usage::

    formation-demo --scenario config/scenarios/seed_4.yaml --out out/demo
    formation-demo --scenario config/scenarios/seed_4.yaml --out /tmp/d --pose-noise 0.003 --no-gif
    formation-demo --scenario config/scenarios/seed_4.yaml --out /tmp/c --camera synthetic

It is ``formation-lab --simulate`` (:mod:`formation_planner.ros.lab`) with a goal and a report: the same
children from :mod:`formation_planner.ros.lab_config`, supervised by the same
:class:`formation_planner.processes.ProcessSupervisor` (restart with back-off, one log per child in
``DIR/logs/``, ``DIR/logs/supervisor.log`` for the starts, exits and restarts, ordered stop). What it
does:

1. starts ``formation-planner``, ``formation-record`` (to ``DIR/run.mcap``, one MCAP file of the stack's
   topics in rosbag2's MCAP storage: Foxglove opens it, ``ros2 bag info DIR/run.mcap`` and
   ``formation-replay DIR/run.mcap`` read it), ``formation-sim-node`` and, per robot (namespace = robot id),
   ``jetbot-driver`` and ``jetbot-motors`` (backend ``none``: the simulator moves the robot; it stops
   ``cmd_timeout_s`` = 0.25 s after its last command, and on ``/formation/estop``, as ``jetbot-motors``
   does); with ``--camera synthetic`` also ``overhead-tracker`` on its synthetic camera, and the
   simulator then publishes only ``/<id>/ground_truth``: poses reach the planner through rendered
   frames only;
2. waits until the planner has every robot's pose, every driver reports and the recorder records,
   then sends the scenario's goal formation on ``/formation/goal`` (explicit slots, the scenario's
   leader) and waits for it to be accepted (a planner restarted meanwhile resumes it from its state
   file, ``DIR/logs/planner_goal.json``);
3. waits for ``/formation/status`` to say ``goal_reached`` (or ``--time-limit``), records one more
   second of the robots holding, then stops every process in order (the planner first: its stop
   plan; then the drivers: their zero command; the recorder last; SIGINT, SIGKILL after 5 s);
4. writes ``DIR/report.json`` (the format of ``formation-sim``, trajectories resampled from the
   recorded ``/<id>/pose`` messages), ``DIR/trajectories.png`` and ``DIR/animation.gif``.

Wall time: one figure, ``wall_s`` in ``report.json`` (``summary.wall_s`` and ``ros.wall_s``) and in
the printed summary: seconds from the start of ``formation-demo`` until every process it started has
stopped and the recording is closed (start-up, the run itself, the settling second, the shutdown);
writing the report and the figures afterwards is not included.

DDS isolation: the simulated robots use the same topic names as real ones, so the run takes its own
``ROS_DOMAIN_ID`` (derived from the process id, never the shell's, which may be a lab's; ``--domain-id``
to choose one) and ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``.

Exit status: 0 when every robot reached its goal without collision, 1 otherwise (the outputs are written
either way), 2 for bad input, 3 when the stack did not start, 130 when interrupted.

Entry point: :func:`main`.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import json
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from formation_msgs_py import names
from formation_msgs_py.status import PlannerState, PlannerStatus

from ..processes import ProcessSupervisor
from .lab_config import (
    LabConfig,
    NodeSection,
    RecorderSection,
    RosSettings,
    SimulatedLab,
    base_station_children,
    isolated_domain_id,
    lab_environment,
    script,
    simulated_robot_children,
)

PROG = "formation-demo"
#: Seconds the demo keeps recording after the goal is reached (the robots holding).
SETTLE_S = 1.0
#: Seconds between SIGINT and SIGKILL when stopping a process.
STOP_GRACE_S = 5.0
#: Default goal tolerance of the planner node (``goal_tolerance_m``), m.
GOAL_TOLERANCE_M = 0.03


def die_with_parent() -> None:
    """``preexec_fn`` for a child process (Linux): it gets SIGTERM when its parent dies, so a killed
    launcher (or test runner) never leaves node processes running. A no-op elsewhere."""
    if not sys.platform.startswith("linux"):
        return
    with contextlib.suppress(Exception):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


#: Marker ids 1..39 are the robots' (40..47 are the floor markers of config/tracker/arena.yaml).
MAX_SYNTHETIC_MARKERS = 39


def synthetic_tracker_command(ids: list[str], out: Path) -> list[str]:
    """``overhead-tracker`` with the synthetic camera for robots ``ids``.

    Writes ``out/tracker_robots.yaml`` giving robot ``ids[k]`` marker ``k + 1`` (80 mm, 100 mm high, as
    config/tracker/robots.yaml does for jetbot1..4), so that any scenario's robots can be rendered.
    """
    import yaml

    from overhead_tracker.live_config import default_config_dir

    robots = {
        rid: {"marker_id": k + 1, "marker_size": 0.08, "marker_height": 0.10} for k, rid in enumerate(ids)
    }
    robots_file = out / "tracker_robots.yaml"
    robots_file.write_text(yaml.safe_dump({"robots": robots}, sort_keys=False))
    params = default_config_dir() / "tracker_synthetic.params.yaml"
    return [
        *script("overhead-tracker", "overhead_tracker.cli.tracker"),
        "--ros-args",
        "--params-file", str(params),
        "-p", f"robots:=[{', '.join(ids)}]",
        "-p", f"robots_file:={robots_file.resolve()}",
    ]  # fmt: skip


def demo_domain_id(pid: int, shell_domain: str | None) -> int:
    """A DDS domain for a run: ``pid % 90 + 5``, never the shell's ``ROS_DOMAIN_ID`` (a lab's)."""
    return isolated_domain_id(pid, shell_domain)


def ros_environment(domain_id: int | None) -> dict[str, str]:
    """The environment of the run: its own DDS domain, on localhost only.

    The simulated robots publish the same topics as real ones (``/jetbot1/pose``...), so the run never
    joins the shell's domain (where a real planner or real JetBots may be listening) unless
    ``domain_id`` says so, and discovery stays on this machine.
    """
    if domain_id is None:
        domain_id = demo_domain_id(os.getpid(), os.environ.get("ROS_DOMAIN_ID"))
    return lab_environment(os.environ, RosSettings(), domain_id, localhost=True)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    p.add_argument("--scenario", required=True, help="scenario YAML (config/scenarios/*.yaml)")
    p.add_argument("--out", required=True, help="output directory (run.mcap, report.json, figures, logs/)")
    p.add_argument(
        "--planner", choices=["scenario", "milp", "ccilq"], default="scenario", help="planner kind"
    )
    p.add_argument(
        "--time-limit", type=float, help="seconds to reach the goal (default: from the path lengths)"
    )
    p.add_argument("--startup-timeout", type=float, default=60.0, help="seconds for the stack to come up")
    p.add_argument("--pose-noise", type=float, default=0.0, help="simulated pose noise (std), m")
    p.add_argument("--slip", type=float, default=0.0, help="simulated wheel slip (fraction of speed lost)")
    p.add_argument("--cmd-latency", type=float, default=0.0, help="simulated command latency, s")
    p.add_argument("--pose-latency", type=float, default=0.0, help="simulated pose latency, s")
    p.add_argument(
        "--camera",
        choices=["none", "synthetic"],
        default="none",
        help="synthetic: the robots' poses reach the planner only through frames rendered from the "
        "simulator's ground truth and the overhead tracker (overhead-tracker, source synthetic)",
    )
    p.add_argument(
        "--no-motors", action="store_true", help="no jetbot-motors beside the drivers (fewer processes)"
    )
    p.add_argument(
        "--domain-id", type=int, help="ROS_DOMAIN_ID of the run (default: from the pid, never the shell's)"
    )
    p.add_argument("--no-gif", action="store_true", help="skip the animation")
    p.add_argument("--no-png", action="store_true", help="skip the trajectory plot")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    return p


class _Watch:
    """Status and driver reports seen by the demo's node."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.drivers: dict[str, dict[str, Any]] = {}

    def on_driver(self, rid: str, msg: Any) -> None:
        with contextlib.suppress(ValueError):
            d = json.loads(msg.data)
            with self.lock:
                self.drivers[rid] = d


def demo_config(scen_path: Path, args: argparse.Namespace, log_dir: Path, bag_path: Path) -> LabConfig:
    """The lab configuration of a demo run: the planner with the demo's goal tolerance, its goal state
    file in the logs (so that a restarted planner resumes the demo's goal, and no other run's), the
    recorder on ``bag_path``, no tracker on a real camera."""
    params = {
        "planner": args.planner,
        "goal_tolerance_m": GOAL_TOLERANCE_M,
        "goal_state_file": str((log_dir / "planner_goal.json").resolve()),
        "restore_goal": True,
    }
    return LabConfig(
        scenario_file=str(scen_path),
        logs=str(log_dir),
        stop_grace_s=STOP_GRACE_S,
        planner=NodeSection(parameters=params),
        tracker=NodeSection(enabled=False),
        recorder=RecorderSection(out=str(bag_path)),
    )


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``formation-demo``."""
    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    wall0 = time.monotonic()
    from ..exceptions import FormationError
    from ..planner import plan_duration_hint
    from ..scenario import load_scenario
    from .bag import BagError

    try:
        scen_path = Path(args.scenario).resolve()
        scen = load_scenario(scen_path)
    except FormationError as ex:
        print(f"{PROG}: error: {ex}", file=sys.stderr)
        return 2
    out = Path(args.out)
    log_dir = out / "logs"
    bag_path = out / "run.mcap"
    ids = list(scen.ids)
    if args.camera == "synthetic" and len(ids) > MAX_SYNTHETIC_MARKERS:
        print(
            f"{PROG}: error: --camera synthetic supports up to {MAX_SYNTHETIC_MARKERS} robots "
            f"(marker ids 1..{MAX_SYNTHETIC_MARKERS}), the scenario has {len(ids)}",
            file=sys.stderr,
        )
        return 2
    try:
        from ..outputs import prepare_output_dir
        from .bag import prepare_output

        prepare_output_dir(log_dir)
        prepare_output(bag_path, overwrite=True)  # the previous run's recording (file or directory) goes
        (log_dir / "planner_goal.json").unlink(missing_ok=True)  # a fresh run: nothing to resume
        cfg = demo_config(scen_path, args, log_dir, bag_path)
        env = ros_environment(args.domain_id)
        lim = scen.limits
        sim = SimulatedLab(
            pose_noise_m=float(args.pose_noise),
            slip=float(args.slip),
            cmd_latency_s=float(args.cmd_latency),
            pose_latency_s=float(args.pose_latency),
            publish_pose=args.camera != "synthetic",
            motors=not args.no_motors,
            limits={"v_max": lim.v_max, "omega_max": lim.omega_max, "v_min": lim.v_min},
        )
        tracker = synthetic_tracker_command(ids, out) if args.camera == "synthetic" else False
        specs = base_station_children(cfg, scen_path, ids, tracker, webview=False)
        specs += simulated_robot_children(scen_path, ids, sim, cfg.restart)
        sup = ProcessSupervisor(log_dir, env)
    except (FormationError, BagError, OSError) as ex:
        print(f"{PROG}: error: {ex}", file=sys.stderr)
        return 2
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    time_limit = args.time_limit if args.time_limit is not None else plan_duration_hint(scen)
    stop = {"signal": 0}

    def on_signal(signum: int, frame: object) -> None:
        stop["signal"] = signum

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    print(
        f"{PROG}: {scen.name} with {len(ids)} robots, ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}, "
        f"time limit {time_limit:.0f} s, output {out}",
        flush=True,
    )
    # Start the processes before this one creates DDS threads (fork with threads is unsafe).
    sup.start_all(specs)
    outcome = "not started"
    exit_codes: dict[str, int | None] = {}
    try:
        outcome = _run(args, scen, ids, sup, time_limit, stop, wall0)
    finally:
        exit_codes = sup.stop_all(STOP_GRACE_S)
        sup.close()
        for s, h in old.items():
            signal.signal(s, h)
    wall_s = time.monotonic() - wall0  # the one wall-time figure (module docstring)
    if outcome in ("bad_start", "no_goal"):
        print(f"{PROG}: the stack did not come up; see {log_dir}/", file=sys.stderr)
        for name, code in exit_codes.items():
            print(f"  {name}: exit {code}", file=sys.stderr)
        return 3
    try:
        report = _write_report(args, scen, bag_path, out, wall_s, exit_codes, outcome)
    except (ValueError, OSError, FormationError) as ex:
        print(f"{PROG}: error: cannot build the report from {bag_path}: {ex}", file=sys.stderr)
        return 1
    from ..outputs import summary_text

    print(summary_text(report))
    wrote = ["report.json"] + ([] if args.no_png else ["trajectories.png"])
    wrote += [] if args.no_gif else ["animation.gif"]
    files = ", ".join(str(out / w) for w in wrote)
    print(f"  outcome {outcome}; wall time {wall_s:.1f} s (start to every process stopped: wall_s)")
    print(f"  wrote {files}")
    print(f"  recording: {bag_path} (one MCAP file: open it in Foxglove, or `ros2 bag info {bag_path}`)")
    if stop["signal"]:
        return 130
    s = report["summary"]
    status = 0 if s["reached"] and s["collisions"] == 0 else 1
    return status


#: The recorder's node (``formation-record``): the demo sends its goal once it records.
_RECORD_NODE = names.RECORD_NODE


def _run(
    args: argparse.Namespace,
    scen: Any,
    ids: list[str],
    sup: ProcessSupervisor,
    time_limit: float,
    stop: dict[str, int],
    wall0: float,
) -> str:
    """Send the goal, wait for the outcome (``goal_reached``, ``time_limit``, ``bad_start``...), keeping
    the children supervised (restarts) meanwhile."""
    import functools

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import String

    from formation_msgs_py.qos import profile

    from .goal_cli import GoalSender
    from .goals import scenario_goal

    rclpy.init(args=[PROG], signal_handler_options=SignalHandlerOptions.NO)
    node = Node(names.DEMO_NODE)
    sender = GoalSender(node)
    watch = _Watch()
    for rid in ids:
        node.create_subscription(
            String,
            names.driver_status_topic(rid),
            functools.partial(watch.on_driver, rid),
            profile(names.subscription_qos(names.DRIVER_STATUS_QOS)),
        )
    executor = SingleThreadedExecutor()  # light callbacks; none in flight once spin() has returned
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, name="demo-executor", daemon=True)
    spinner.start()
    recorded = [names.STATUS_TOPIC, names.GOAL_TOPIC, *names.robot_topics(ids)]

    def say(msg: str) -> None:
        if not args.quiet:
            print(f"{PROG}: [{time.monotonic() - wall0:6.1f} s] {msg}", flush=True)

    sup.on_event = say

    def broken() -> str | None:
        if stop["signal"]:
            return "interrupted"
        sup.poll()  # restarts, with back-off
        if sup.failed:
            return "process(es) failed: " + ", ".join(f"{n} ({sup.children[n].gave_up})" for n in sup.failed)
        return None

    def wait_for(pred: Callable[[], bool], timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if pred():
                return True
            if broken():
                return False
            time.sleep(0.05)
        return False

    def recording() -> bool:
        return all(
            any(i.node_name == _RECORD_NODE for i in node.get_subscriptions_info_by_topic(t))
            for t in recorded
        )

    try:
        say(f"started {', '.join(sup.children)}; waiting for the stack")

        def ready() -> bool:
            st = sender.status
            with watch.lock:
                drivers = set(watch.drivers)
            up = st is not None and st.state is not PlannerState.WAITING_FOR_POSES and drivers >= set(ids)
            return up and recording()

        if not wait_for(ready, args.startup_timeout):
            say(f"the stack did not come up: {broken() or 'timeout'}; last status {sender.status}")
            return "interrupted" if stop["signal"] else "bad_start"
        gid = f"{PROG}-{os.getpid()}"
        ok, msg = sender.send(scenario_goal(scen, gid), timeout=20.0)
        say(f"goal {msg}")
        if not ok:
            return "no_goal"
        end = time.monotonic() + time_limit
        last_print = 0.0
        outcome = "time_limit"
        while time.monotonic() < end:
            why = broken()
            if why:
                outcome = why
                break
            st: PlannerStatus | None = sender.status
            if (
                st is not None
                and st.state is PlannerState.GOAL_REACHED
                and st.goal
                and st.goal.get("id") == gid
            ):
                outcome = "goal_reached"
                break
            if st is not None and time.monotonic() - last_print > 5.0:
                last_print = time.monotonic()
                errs = ", ".join(f"{k} {v:.2f} m" for k, v in st.goal_errors_m.items())
                med = st.solve_ms.get("median")
                say(f"{st.state.value}: to goal {errs}; solve median {med} ms")
            time.sleep(0.05)
        say(f"{outcome}; recording {SETTLE_S:g} s more")
        time.sleep(SETTLE_S)
        return outcome
    finally:
        sup.stop_all(STOP_GRACE_S)  # in order, the recorder last: the bag ends with the robots stopped
        executor.shutdown(timeout_sec=2.0)
        spinner.join(timeout=3.0)
        node.destroy_node()
        rclpy.try_shutdown()


def _write_report(
    args: argparse.Namespace,
    scen: Any,
    bag_path: Path,
    out: Path,
    wall_s: float,
    exit_codes: dict[str, int | None],
    outcome: str,
) -> dict[str, Any]:
    from ..outputs import run_view, write_outputs
    from ..planner import make_planner
    from ..sim import report_dict
    from .bag import topic_counts
    from .report import load_run, run_result

    run = load_run(bag_path, scen.ids)
    st = run.last_status or {}
    kind = st.get("planner") or (scen.planner.kind.value if args.planner == "scenario" else args.planner)
    dt = make_planner(scen, kind).dt
    res = run_result(scen, run, kind, dt, GOAL_TOLERANCE_M, wall_s=wall_s)
    report = report_dict(res)
    counts = topic_counts(bag_path)
    report["ros"] = {
        "outcome": outcome,
        "domain_id": int(os.environ.get("ROS_DOMAIN_ID", "0")),
        "bag": str(bag_path),
        "topics": {f"{t} [{m}]": n for (t, m), n in sorted(counts.items())},
        "processes": exit_codes,
        "wall_s": round(wall_s, 2),
    }
    view = run_view(res)
    write_outputs(report, view, out, png=not args.no_png, gif=not args.no_gif)
    return report


if __name__ == "__main__":
    sys.exit(main())
