"""The lab's bring-up: typed configuration and the child processes it describes (pure: no ROS import).

``formation-lab --config config/lab/lab.yaml`` (:mod:`formation_planner.ros.lab`) and
``formation-demo`` (:mod:`formation_planner.ros.demo`) both start the base station's processes from a
:class:`LabConfig` with the same functions here, and supervise them with
:class:`formation_planner.processes.ProcessSupervisor`:

* :func:`base_station_children`: the planner, the tracker (``overhead-tracker`` on the real camera,
  or on its synthetic camera), the recorder (``formation-record``) and, optionally, the live view
  (``formation-webview``);
* :func:`simulated_robot_children`: the simulated lab instead of real JetBots: ``formation-sim-node``
  (the robots' motion and, without a tracker, their poses) and each robot's own two processes,
  ``jetbot-driver`` and ``jetbot-motors`` (backend ``none``: the simulator moves the robot), in the
  robot's namespace;
* :func:`lab_environment`: the ROS environment of every child (domain, discovery range, static peers).

The YAML (``config/lab/lab.yaml`` documents every key) is read by :func:`load_lab_config`: unknown
keys, wrong types and missing files are one-line errors naming the key (:class:`LabConfigError`).

Stop order (``ChildSpec.stop_stage``): the planner and the tracker first (the planner's SIGINT sends
every robot its stop plan), then the drivers (their zero command) and the live view, then the motors
and the simulator, the recorder last (the recording ends with the robots stopped).
"""

from __future__ import annotations

import datetime
import math
import re
import shutil
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from ..config import Validator
from ..exceptions import FormationError, ScenarioError
from ..processes import ChildSpec, RestartMode, RestartPolicy
from .settings import DEFAULT_SCENARIO, REPO_ROOT, resolve_config_path


class LabConfigError(FormationError, ValueError):
    """A lab configuration that cannot be used; the message names the key and the value."""


_v = Validator(LabConfigError)

#: Values of ``ROS_AUTOMATIC_DISCOVERY_RANGE`` (ROS 2 Jazzy).
DISCOVERY_RANGES = ("SUBNET", "LOCALHOST", "OFF", "SYSTEM_DEFAULT")
#: A ROS parameter name (dotted for nested settings).
PARAMETER_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*(\.[A-Za-z][A-Za-z0-9_]*)*$")
#: Stop stages (lower first).
STAGE_PLANNER, STAGE_DRIVERS, STAGE_ROBOTS, STAGE_RECORDER = 0, 1, 2, 3


@dataclass(frozen=True)
class RosSettings:
    """The ROS environment every child gets.

    Attributes
    ----------
    domain_id : int or None
        ``ROS_DOMAIN_ID`` (None: the shell's; 0..101 on Linux with Fast DDS).
    discovery_range : str
        ``ROS_AUTOMATIC_DISCOVERY_RANGE``: ``SUBNET`` (the machines of the lab), ``LOCALHOST``, ``OFF``
        (static peers only) or ``SYSTEM_DEFAULT``.
    static_peers : tuple of str
        ``ROS_STATIC_PEERS`` (addresses of the JetBots, where the Wi-Fi drops multicast).
    rmw_implementation : str
        ``RMW_IMPLEMENTATION`` (every machine of the lab must use the same).
    """

    domain_id: int | None = field(default=None, metadata={"ge": 0, "le": 232})
    discovery_range: str = field(default="SUBNET", metadata={"choices": DISCOVERY_RANGES})
    static_peers: tuple[str, ...] = ()
    rmw_implementation: str = "rmw_fastrtps_cpp"


@dataclass(frozen=True)
class NodeSection:
    """One node process: whether it runs, its ROS parameters file and extra parameters.

    Attributes
    ----------
    enabled : bool
    params_file : str
        ``--params-file`` (empty: none); absolute, relative to the working directory or to the
        repository.
    parameters : mapping of str to value
        ``-p name:=value`` after the file (scalars or lists of one type).
    """

    enabled: bool = True
    params_file: str = ""
    parameters: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))


@dataclass(frozen=True)
class RecorderSection:
    """The recorder (``formation-record``).

    Attributes
    ----------
    enabled : bool
    out : str
        The recording; ``{time}`` becomes the start time (``2026-12-20_141203``). A restarted recorder
        writes a new file (``run_2.mcap`` when there is no ``{time}``), never over the first.
    """

    enabled: bool = True
    out: str = "runs/{time}.mcap"


@dataclass(frozen=True)
class WebviewSection(NodeSection):
    """The live view (``formation-webview``, optional: it may not be installed)."""

    enabled: bool = False
    command: str = "formation-webview"


@dataclass(frozen=True)
class LabConfig:
    """What ``formation-lab`` starts (``config/lab/lab.yaml`` documents every key)."""

    scenario_file: str = DEFAULT_SCENARIO
    logs: str = "runs/logs"
    stop_grace_s: float = 5.0
    ros: RosSettings = field(default_factory=RosSettings)
    restart: RestartPolicy = field(default_factory=RestartPolicy)
    planner: NodeSection = field(default_factory=NodeSection)
    tracker: NodeSection = field(default_factory=NodeSection)
    recorder: RecorderSection = field(default_factory=RecorderSection)
    webview: WebviewSection = field(default_factory=WebviewSection)


_SECTIONS = {"planner": NodeSection, "tracker": NodeSection, "webview": WebviewSection}


def _parameter_value(v: Any, where: str) -> Any:
    if isinstance(v, (bool, str)):
        return v
    if isinstance(v, (int, float)):
        if not math.isfinite(float(v)):
            raise LabConfigError(f"{where} must be finite, got {v!r}")
        return v
    if isinstance(v, list):
        kinds = {bool if isinstance(x, bool) else type(x) for x in v}
        if not kinds <= {bool, int, float, str} or (len(kinds) > 1 and kinds != {int, float}):
            raise LabConfigError(f"{where} must be a list of numbers, booleans or strings, got {v!r}")
        return [float(x) for x in v] if kinds == {int, float} else list(v)
    raise LabConfigError(f"{where} must be a number, a boolean, a string or a list of them, got {v!r}")


def _parameters(raw: Any, where: str) -> Mapping[str, Any]:
    if raw is None:
        return MappingProxyType({})
    m = _v.as_mapping(raw, where)
    out: dict[str, Any] = {}
    for k, v in m.items():
        if not isinstance(k, str) or not PARAMETER_NAME.match(k):
            raise LabConfigError(f"{where}: {k!r} is not a ROS parameter name (letters, digits, _, dots)")
        out[k] = _parameter_value(v, f"{where}.{k}")
    return MappingProxyType(out)


def lab_config_from_mapping(data: Mapping[str, Any], where: str = "lab") -> LabConfig:
    """A :class:`LabConfig` from the YAML mapping (raises LabConfigError naming the key)."""
    try:
        return _lab_config(data, where)
    except LabConfigError:
        raise
    except FormationError as ex:  # a section's own validate()
        raise LabConfigError(str(ex)) from None


def _lab_config(data: Mapping[str, Any], where: str) -> LabConfig:
    data = dict(_v.as_mapping(data, where))
    sections: dict[str, Any] = {}
    for name, cls in _SECTIONS.items():
        if name not in data:
            continue
        raw = dict(_v.as_mapping(data.pop(name) or {}, f"{where}.{name}"))
        params = _parameters(raw.pop("parameters", None), f"{where}.{name}.parameters")
        if raw.get("params_file") in ("", None):
            raw.pop("params_file", None)  # empty: no parameters file
        typed = _v.from_mapping(cls, raw, f"{where}.{name}")
        sections[name] = type(typed)(**{**typed.__dict__, "parameters": params})
    cfg = _v.from_mapping(LabConfig, data, where)
    if sections:
        cfg = LabConfig(**{**cfg.__dict__, **sections})
    if "scenario_file" in cfg.planner.parameters:
        raise LabConfigError(
            f"{where}.planner.parameters.scenario_file: give the scenario once, as {where}.scenario_file"
        )
    cfg.restart.validate(f"{where}.restart")
    if not cfg.stop_grace_s > 0:
        raise LabConfigError(f"{where}.stop_grace_s must be > 0, got {cfg.stop_grace_s!r}")
    return cfg


def load_lab_config(path: str | Path) -> LabConfig:
    """Read and check a lab configuration file; every file it names must exist.

    Raises
    ------
    LabConfigError
        One line naming the file, the key and the value.
    """
    try:
        data = _v.load_yaml(path)
    except UnicodeDecodeError as ex:
        raise LabConfigError(f"{path} is not a text file (not UTF-8 at byte {ex.start})") from None
    cfg = lab_config_from_mapping(data, str(path))
    check_files(cfg, str(path))
    return cfg


def _file(value: str, key: str) -> Path:
    try:
        return resolve_config_path(value, key)
    except ScenarioError as ex:
        raise LabConfigError(str(ex)) from None


def check_files(cfg: LabConfig, where: str) -> None:
    """Every input file the configuration names exists (raises LabConfigError naming the key)."""
    _file(cfg.scenario_file, f"{where}: scenario_file")
    for name in _SECTIONS:
        sec = getattr(cfg, name)
        if sec.enabled and sec.params_file:
            _file(sec.params_file, f"{where}: {name}.params_file")


# -- the children ----------------------------------------------------------------------------------------


def script(name: str, module: str) -> list[str]:
    """The installed entry script ``name`` beside this interpreter, else ``python -m module``."""
    exe = Path(sys.executable).parent / name
    return [str(exe)] if exe.exists() else [sys.executable, "-m", module]


def ros_value(v: Any) -> str:
    """A parameter value as rcl reads it after ``-p name:=`` (YAML; strings quoted when they would read
    as another type)."""
    import yaml

    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, list):
        return "[" + ", ".join(ros_value(x) for x in v) + "]"
    text = str(v)
    return text if yaml.safe_load(text) == text and text.strip() == text else repr(text)


def node_arguments(sec: NodeSection, extra: Mapping[str, Any], where: str) -> list[str]:
    """``--ros-args [--params-file F] -p k:=v ...``: ``extra`` first, the section's own parameters last
    (they win)."""
    args = ["--ros-args"]
    if sec.params_file:
        args += ["--params-file", str(_file(sec.params_file, f"{where}.params_file"))]
    for k, v in {**extra, **sec.parameters}.items():
        args += ["-p", f"{k}:={ros_value(v)}"]
    return args


def recording_path(pattern: str, start: int, now: datetime.datetime | None = None) -> str:
    """The recorder's ``out`` for its start number ``start``: ``{time}`` expanded; a restart without
    ``{time}`` gets ``_<start>`` before the suffix."""
    stamp = (now or datetime.datetime.now()).strftime("%Y-%m-%d_%H%M%S")
    out = pattern.replace("{time}", stamp)
    if start > 1 and "{time}" not in pattern:
        p = Path(out)
        out = str(p.with_name(f"{p.stem}_{start}{p.suffix}"))
    return out


def scenario_ids(scenario_file: Path) -> list[str]:
    from ..scenario import load_scenario

    return list(load_scenario(scenario_file).ids)


def base_station_children(
    cfg: LabConfig,
    scenario_file: Path,
    ids: Sequence[str],
    tracker: list[str] | bool | None = True,
    webview: bool | None = None,
) -> list[ChildSpec]:
    """The base station's children: planner, tracker, recorder, live view.

    Parameters
    ----------
    cfg : LabConfig
    scenario_file : Path
        The resolved scenario file (the planner's; the recorder's and the tracker's robots).
    ids : sequence of str
        The scenario's robots.
    tracker : bool or list of str
        True: the configured ``overhead-tracker`` (if enabled); False: none (the simulator publishes
        the poses); a list: this command instead (the synthetic camera of ``formation-demo``).
    webview : bool, optional
        Override ``cfg.webview.enabled``.

    Raises
    ------
    LabConfigError
        A parameters file that does not exist, or a live view that is not installed.
    """
    pol = cfg.restart
    out: list[ChildSpec] = []
    if cfg.planner.enabled:
        cmd = script("formation-planner", "formation_planner.ros.planner_node")
        cmd += node_arguments(cfg.planner, {"scenario_file": str(scenario_file)}, "planner")
        out.append(ChildSpec("planner", cmd, restart=pol, stop_stage=STAGE_PLANNER))
    if isinstance(tracker, list):
        out.append(ChildSpec("tracker", tracker, restart=pol, stop_stage=STAGE_PLANNER))
    elif tracker and cfg.tracker.enabled:
        cmd = script("overhead-tracker", "overhead_tracker.cli.tracker")
        cmd += node_arguments(cfg.tracker, {"robots": list(ids)}, "tracker")
        out.append(ChildSpec("tracker", cmd, restart=pol, stop_stage=STAGE_PLANNER))
    if cfg.recorder.enabled:
        rec = script("formation-record", "formation_planner.ros.record")

        def recorder(start: int) -> list[str]:
            path = recording_path(cfg.recorder.out, start)
            return [*rec, "--out", path, "--scenario", str(scenario_file), "--overwrite"]

        # a recorder exits 0 after a signal; killed, its recording lacks its index: start a new one
        out.append(ChildSpec("recorder", recorder, restart=pol, stop_stage=STAGE_RECORDER))
    on = cfg.webview.enabled if webview is None else webview
    if on:
        exe = Path(sys.executable).parent / cfg.webview.command
        found = str(exe) if exe.exists() else shutil.which(cfg.webview.command)
        if found is None:
            raise LabConfigError(
                f"webview: {cfg.webview.command!r} is not installed (the live view: docs/world_view.md); "
                "disable it (webview.enabled: false, or --no-webview)"
            )
        cmd = [found, *node_arguments(cfg.webview, {}, "webview")]
        out.append(ChildSpec("webview", cmd, restart=pol, required=False, stop_stage=STAGE_DRIVERS))
    return out


@dataclass(frozen=True)
class SimulatedLab:
    """The simulated robots' settings (``formation-sim-node`` parameters and the drivers' limits).

    Attributes
    ----------
    pose_noise_m, slip, cmd_latency_s, pose_latency_s : float
        ``formation-sim-node``'s parameters of the same names.
    publish_pose : bool
        The simulator publishes ``/<id>/pose`` (False: a tracker renders them from the ground truth).
    motors : bool
        Run each robot's ``jetbot-motors`` (backend ``none``) beside its driver, as on a JetBot.
    limits : mapping
        ``limits.*`` parameters of every driver (the scenario's robot limits).
    """

    pose_noise_m: float = 0.0
    slip: float = 0.0
    cmd_latency_s: float = 0.0
    pose_latency_s: float = 0.0
    publish_pose: bool = True
    motors: bool = True
    limits: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))


def simulated_robot_children(
    scenario_file: Path, ids: Sequence[str], sim: SimulatedLab, restart: RestartPolicy
) -> list[ChildSpec]:
    """``formation-sim-node`` and, per robot, ``jetbot-driver`` and ``jetbot-motors`` in its namespace."""
    cmd = script("formation-sim-node", "formation_planner.ros.sim_node")
    cmd += ["--ros-args", "-p", f"scenario_file:={scenario_file}"]
    for k in ("pose_noise_m", "slip", "cmd_latency_s", "pose_latency_s"):
        cmd += ["-p", f"{k}:={float(getattr(sim, k))!r}"]
    if not sim.publish_pose:
        cmd += ["-p", "publish_pose:=false"]
    out = [ChildSpec("sim", cmd, restart=restart, stop_stage=STAGE_ROBOTS)]
    for rid in ids:
        drv = [*script("jetbot-driver", "jetbot_driver.cli"), "--ros-args", "-r", f"__ns:=/{rid}"]
        for k, v in sim.limits.items():
            drv += ["-p", f"limits.{k}:={float(v)!r}"]
        out.append(ChildSpec(f"driver_{rid}", drv, restart=restart, stop_stage=STAGE_DRIVERS))
        if sim.motors:
            mot = script("jetbot-motors", "jetbot_driver.motors_cli")
            mot += ["--ros-args", "-r", f"__ns:=/{rid}", "-p", "motors.backend:=none"]
            out.append(ChildSpec(f"motors_{rid}", mot, restart=restart, stop_stage=STAGE_ROBOTS))
    return out


def lab_environment(
    base: Mapping[str, str], ros: RosSettings, domain_id: int | None = None, localhost: bool = False
) -> dict[str, str]:
    """The children's environment: ``base`` with the ROS variables of ``ros`` (``domain_id`` and
    ``localhost`` override them: a simulated lab never joins the lab's domain)."""
    env = dict(base)
    dom = domain_id if domain_id is not None else ros.domain_id
    if dom is not None:
        env["ROS_DOMAIN_ID"] = str(dom)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST" if localhost else ros.discovery_range
    if ros.static_peers and not localhost:
        env["ROS_STATIC_PEERS"] = ";".join(ros.static_peers)
    elif localhost:
        env.pop("ROS_STATIC_PEERS", None)
    env["RMW_IMPLEMENTATION"] = ros.rmw_implementation
    env["PYTHONUNBUFFERED"] = "1"
    env.setdefault("MPLBACKEND", "Agg")
    return env


def isolated_domain_id(pid: int, shell_domain: str | None) -> int:
    """A DDS domain for a simulated run: ``pid % 90 + 5``, never the shell's ``ROS_DOMAIN_ID`` (a
    lab's)."""
    d = pid % 90 + 5
    if shell_domain is not None and shell_domain.strip() == str(d):
        d = (d - 5 + 1) % 90 + 5
    return d


def run_directory(logs: str, now: datetime.datetime | None = None) -> Path:
    """``<logs>/<start time>``: the log directory of one run (relative to the working directory)."""
    stamp = (now or datetime.datetime.now()).strftime("%Y-%m-%d_%H%M%S")
    return Path(logs).expanduser() / stamp


__all__ = [
    "REPO_ROOT",
    "LabConfig",
    "LabConfigError",
    "RestartMode",
    "SimulatedLab",
    "base_station_children",
    "lab_environment",
    "load_lab_config",
    "simulated_robot_children",
]
