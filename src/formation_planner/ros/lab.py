"""``formation-lab --config config/lab/lab.yaml``: the base station's processes, supervised, in one command.

Usage::

    formation-lab --config config/lab/lab.yaml                  # the lab: tracker, planner, recorder
    formation-lab --config config/lab/lab.yaml --webview        # ...and the live view
    formation-lab --config config/lab/lab.yaml --simulate       # no hardware: simulated JetBots instead
    formation-lab --config config/lab/lab.yaml --check          # check the configuration and exit

It starts, each as its own process with its own log file (``<logs>/<start time>/<name>.log``;
``supervisor.log`` there lists every start, exit and restart):

* ``formation-planner`` with the configuration's scenario and parameters;
* ``overhead-tracker`` on the real camera, with its parameters (``tracker`` section);
* ``formation-record`` (``recorder`` section): the stack's topics to a rosbag2 MCAP recording;
* ``formation-webview`` (the live view) when ``webview.enabled`` or ``--webview``; it may be missing
  (``--no-webview``).

A child that exits is restarted with back-off (``restart`` section: 1 s, doubling up to 30 s; a child
that ran 30 s starts again at 1 s); a restarted planner resumes the goal in force from its state file.
A child that exits with 2 (bad parameters or files) is not restarted; when that is the planner, or a
child gave up, ``formation-lab`` stops everything and exits 1.

Ctrl-C (SIGINT) or SIGTERM stops every child in order: the planner first (its stop plan makes every
driver command zero), the tracker, the live view, the recorder last; SIGKILL for a child still running
``stop_grace_s`` after its SIGINT. The JetBots' own processes (``jetbot-driver``, ``jetbot-motors``,
systemd units on each robot) are not started here; they stop the robot on their own when plans or poses
stop (docs/lab_setup.md).

``--simulate`` runs the same base station with simulated JetBots instead of the camera and the robots:
``formation-sim-node`` publishes the poses, and every robot's ``jetbot-driver`` and ``jetbot-motors``
(backend ``none``) run here in the robot's namespace. The simulated lab takes its own ROS domain
(``--domain-id``, default from the process id, never the lab's) on localhost only: simulated robots
publish the real robots' topic names.

Exit status: 0 after Ctrl-C or SIGTERM, 1 when a required child failed for good, 2 for a bad
configuration (one line naming the key).

Entry point: :func:`main`.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from pathlib import Path
from types import FrameType

from ..exceptions import FormationError
from ..processes import ChildSpec, ProcessSupervisor
from .lab_config import (
    LabConfig,
    SimulatedLab,
    base_station_children,
    isolated_domain_id,
    lab_environment,
    load_lab_config,
    run_directory,
    scenario_ids,
    simulated_robot_children,
)
from .settings import resolve_config_path

PROG = "formation-lab"
#: Seconds between two looks at the children.
POLL_S = 0.1


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    p.add_argument("--config", required=True, help="lab configuration (config/lab/lab.yaml)")
    w = p.add_mutually_exclusive_group()
    w.add_argument("--webview", dest="webview", action="store_true", default=None, help="start the live view")
    w.add_argument("--no-webview", dest="webview", action="store_false", help="do not start the live view")
    p.add_argument(
        "--simulate", action="store_true", help="simulated JetBots instead of the camera and the robots"
    )
    p.add_argument(
        "--domain-id", type=int, help="ROS_DOMAIN_ID (default: the configuration's; --simulate: from the pid)"
    )
    p.add_argument("--logs", help="log directory (default: the configuration's logs/<start time>)")
    p.add_argument("--check", action="store_true", help="check the configuration, print the commands, exit")
    return p


def lab_children(
    cfg: LabConfig, simulate: bool, webview: bool | None, sim: SimulatedLab | None = None
) -> tuple[list[ChildSpec], list[str]]:
    """The children of a lab run and the scenario's robots (raises FormationError)."""
    scen_path = resolve_config_path(cfg.scenario_file, "scenario_file")
    ids = scenario_ids(scen_path)
    if not simulate:
        return base_station_children(cfg, scen_path, ids, True, webview), ids
    if sim is None:
        from ..scenario import load_scenario

        lim = load_scenario(scen_path).limits
        sim = SimulatedLab(limits={"v_max": lim.v_max, "omega_max": lim.omega_max, "v_min": lim.v_min})
    specs = base_station_children(cfg, scen_path, ids, False, webview)
    return [*specs, *simulated_robot_children(scen_path, ids, sim, cfg.restart)], ids


class _Signals:
    def __init__(self) -> None:
        self.signal = 0
        self.old = {s: signal.signal(s, self.handler) for s in (signal.SIGINT, signal.SIGTERM)}

    def handler(self, signum: int, frame: FrameType | None) -> None:
        self.signal = signum

    def restore(self) -> None:
        for s, h in self.old.items():
            signal.signal(s, h)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``formation-lab``."""
    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    try:
        cfg = load_lab_config(args.config)
        specs, ids = lab_children(cfg, args.simulate, args.webview)
        log_dir = Path(args.logs) if args.logs else run_directory(cfg.logs)
        if args.simulate:
            dom = args.domain_id
            if dom is None:
                dom = isolated_domain_id(os.getpid(), os.environ.get("ROS_DOMAIN_ID"))
            env = lab_environment(os.environ, cfg.ros, dom, localhost=True)
        else:
            env = lab_environment(os.environ, cfg.ros, args.domain_id)
        if args.check:
            print(f"{PROG}: {args.config} is valid; robots {ids}; logs in {log_dir}/")
            for s in specs:
                print(f"  {s.name}: {' '.join(s.argv(1))}")
            return 0
        sup = ProcessSupervisor(log_dir, env, on_event=lambda t: print(f"{PROG}: {t}", flush=True))
    except FormationError as ex:
        print(f"{PROG}: error: {ex}", file=sys.stderr)
        return 2
    where = "simulated JetBots" if args.simulate else "the lab"
    print(
        f"{PROG}: {where}, robots {ids}, ROS_DOMAIN_ID={env.get('ROS_DOMAIN_ID', '(unset)')}, "
        f"ROS_AUTOMATIC_DISCOVERY_RANGE={env['ROS_AUTOMATIC_DISCOVERY_RANGE']}; logs in {log_dir}/; "
        "Ctrl-C stops everything",
        flush=True,
    )
    sig = _Signals()
    status = 0
    try:
        sup.start_all(specs)
        while not sig.signal:
            sup.poll()
            if sup.failed:
                sup.event(f"stopping: {', '.join(sup.failed)} failed for good")
                status = 1
                break
            time.sleep(POLL_S)
        if sig.signal:
            sup.event(f"{signal.Signals(sig.signal).name}: stopping every process")
    finally:
        sup.stop_all(cfg.stop_grace_s)
        sup.close()
        sig.restore()
    return status


if __name__ == "__main__":
    sys.exit(main())
