"""The lab's configuration (config/lab/lab.yaml) and the children it describes, without ROS."""

from __future__ import annotations

import dataclasses
import datetime
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from formation_planner.config import to_mapping
from formation_planner.ros.lab_config import (
    STAGE_DRIVERS,
    STAGE_PLANNER,
    STAGE_RECORDER,
    STAGE_ROBOTS,
    LabConfig,
    LabConfigError,
    RosSettings,
    SimulatedLab,
    base_station_children,
    lab_config_from_mapping,
    lab_environment,
    load_lab_config,
    recording_path,
    ros_value,
    simulated_robot_children,
)

REPO = Path(__file__).resolve().parents[2]
LAB = REPO / "config" / "lab" / "lab.yaml"
SEED4 = REPO / "config" / "scenarios" / "seed_4.yaml"
IDS = ["jetbot1", "jetbot2", "jetbot3"]


def flatten(d, prefix=""):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict) and k != "parameters":
            out.update(flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def test_the_shipped_lab_yaml_documents_every_key_with_its_default():
    data = yaml.safe_load(LAB.read_text())
    values = flatten(data)
    defaults = flatten(to_mapping(LabConfig()))
    assert set(values) == set(defaults)
    examples = {"tracker.parameters", "planner.parameters", "planner.params_file", "tracker.params_file"}
    for k, v in defaults.items():
        if k in examples:
            continue
        got = values[k] if values[k] != "" else None
        assert got == v or (got is None and v == ""), f"lab.yaml: {k} is {values[k]!r}, the default is {v!r}"
    cfg = load_lab_config(LAB)
    assert cfg.tracker.parameters["source"] == "device" and cfg.planner.parameters == {"planner": "scenario"}


def arg(cmd: list[str], name: str) -> str:
    """The value of ``-p name:=value`` in a command."""
    hits = [c.split(":=", 1)[1] for c in cmd if c.startswith(f"{name}:=")]
    assert len(hits) == 1, (name, cmd)
    return hits[0]


def test_the_base_station_children_follow_the_configuration():
    cfg = load_lab_config(LAB)
    specs = {s.name: s for s in base_station_children(cfg, SEED4, IDS)}
    assert list(specs) == ["planner", "tracker", "recorder"]  # no live view unless asked
    planner = specs["planner"].argv(1)
    assert planner[0].endswith("formation-planner") and planner[1] == "--ros-args"
    assert planner[planner.index("--params-file") + 1] == str(REPO / "config" / "ros" / "planner.yaml")
    assert arg(planner, "scenario_file") == str(SEED4) and arg(planner, "planner") == "scenario"
    tracker = specs["tracker"].argv(1)
    assert tracker[0].endswith("overhead-tracker")
    assert arg(tracker, "robots") == "[jetbot1, jetbot2, jetbot3]" and arg(tracker, "source") == "device"
    assert yaml.safe_load(arg(tracker, "device")) == "0"  # a string, as the tracker wants
    rec1, rec2 = specs["recorder"].argv(1), specs["recorder"].argv(2)
    assert rec1[0].endswith("formation-record") and "--scenario" in rec1
    assert rec1[rec1.index("--out") + 1].startswith("runs/") and rec1[rec1.index("--out") + 1].endswith(
        ".mcap"
    )
    stages = {n: s.stop_stage for n, s in specs.items()}
    assert stages == {"planner": STAGE_PLANNER, "tracker": STAGE_PLANNER, "recorder": STAGE_RECORDER}
    assert rec2[0] == rec1[0]
    with pytest.raises(LabConfigError, match="formation-nothing"):
        off = dataclasses.replace(cfg, webview=dataclasses.replace(cfg.webview, command="formation-nothing"))
        base_station_children(off, SEED4, IDS, webview=True)


def test_a_live_view_that_is_installed_is_an_optional_child(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    exe = tmp_path / "fake-webview"
    exe.write_text("#!/bin/sh\nexit 0\n")
    exe.chmod(0o755)
    monkeypatch.setenv("PATH", f"{tmp_path}:/usr/bin:/bin")
    cfg = lab_config_from_mapping(
        {"webview": {"enabled": True, "command": "fake-webview", "parameters": {"port": 0}}}
    )
    spec = {s.name: s for s in base_station_children(cfg, SEED4, IDS, tracker=False)}["webview"]
    assert spec.argv(1) == [str(exe), "--ros-args", "-p", "port:=0"] and not spec.required
    assert spec.stop_stage == STAGE_DRIVERS


def test_simulated_robots_are_the_simulator_and_each_robots_driver_and_motors():
    sim = SimulatedLab(pose_noise_m=0.003, limits={"v_max": 0.25})
    specs = {s.name: s for s in simulated_robot_children(SEED4, IDS, sim, LabConfig().restart)}
    assert set(specs) == {"sim"} | {f"{k}_{r}" for r in IDS for k in ("driver", "motors")}
    assert float(arg(specs["sim"].argv(1), "pose_noise_m")) == 0.003
    drv = specs["driver_jetbot2"].argv(1)
    assert "__ns:=/jetbot2" in drv and float(arg(drv, "limits.v_max")) == 0.25
    assert arg(specs["motors_jetbot2"].argv(1), "motors.backend") == "none"
    # the stop order: drivers (their zero command) before the motors and the simulator
    assert (
        specs["driver_jetbot1"].stop_stage
        == STAGE_DRIVERS
        < specs["motors_jetbot1"].stop_stage
        == STAGE_ROBOTS
    )
    assert "motors_jetbot1" not in {
        s.name
        for s in simulated_robot_children(
            SEED4, IDS, dataclasses.replace(sim, motors=False), LabConfig().restart
        )
    }


def test_recordings_never_overwrite_each_other_after_a_restart():
    t = datetime.datetime(2026, 12, 20, 14, 12, 3)
    assert recording_path("runs/{time}.mcap", 1, t) == "runs/2026-12-20_141203.mcap"
    assert recording_path("out/run.mcap", 1, t) == "out/run.mcap"
    assert recording_path("out/run.mcap", 2, t) == "out/run_2.mcap"


@pytest.mark.parametrize(
    "value", [0.2, 3, True, False, "world", "0", "true", "3.5", "a b", [1.0, 2.0], ["x", "1"]]
)
def test_parameter_values_reach_rcl_with_their_type(value):
    assert yaml.safe_load(ros_value(value)) == value


def test_the_ros_environment_of_the_children():
    ros = RosSettings(domain_id=42, discovery_range="SUBNET", static_peers=("192.168.1.21", "192.168.1.22"))
    env = lab_environment({"ROS_DOMAIN_ID": "7", "PATH": "/bin"}, ros)
    assert env["ROS_DOMAIN_ID"] == "42" and env["ROS_STATIC_PEERS"] == "192.168.1.21;192.168.1.22"
    assert (
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET" and env["RMW_IMPLEMENTATION"] == "rmw_fastrtps_cpp"
    )
    assert lab_environment({"ROS_DOMAIN_ID": "7"}, RosSettings())["ROS_DOMAIN_ID"] == "7"  # the shell's
    sim = lab_environment({"ROS_STATIC_PEERS": "10.0.0.1"}, ros, 55, localhost=True)
    assert sim["ROS_DOMAIN_ID"] == "55" and sim["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert "ROS_STATIC_PEERS" not in sim  # a simulated lab never reaches for the robots


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("bogus: 1\n", "unknown key(s) ['bogus']"),
        ("ros: {discovery_range: WIDE}\n", "ros.discovery_range must be one of"),
        ("ros: {domain_id: 500}\n", "ros.domain_id must be <= 232"),
        ("restart: {max_backoff_s: 0.5}\n", "max_backoff_s (0.5 s) must be >= initial_backoff_s"),
        ("restart: {mode: sometimes}\n", "restart.mode must be one of"),
        ("planner: {parameters: {scenario_file: x.yaml}}\n", "give the scenario once"),
        ("planner: {parameters: {'bad name': 1}}\n", "is not a ROS parameter name"),
        ("tracker: {parameters: {device: {a: 1}}}\n", "tracker.parameters.device must be a number"),
        ("tracker: {params_file: nowhere.yaml}\n", "tracker.params_file: no file 'nowhere.yaml'"),
        ("scenario_file: nowhere.yaml\n", "scenario_file: no file"),
        ("stop_grace_s: 0\n", "stop_grace_s must be > 0"),
        ("- a list\n", "the top level must be a mapping"),
        ("planner: [1\n", "is not valid YAML"),
    ],
)
def test_bad_configurations_are_one_line_errors_naming_the_key(tmp_path: Path, text: str, message: str):
    f = tmp_path / "lab.yaml"
    f.write_text(text)
    with pytest.raises(LabConfigError) as ei:
        load_lab_config(f)
    assert message in str(ei.value) and "\n" not in str(ei.value)


def run_lab(*args: str) -> subprocess.CompletedProcess[str]:
    exe = Path(sys.executable).parent / "formation-lab"
    return subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=60, cwd=REPO)


def test_formation_lab_checks_a_configuration_and_exits_2_with_one_line_for_a_bad_one(tmp_path: Path):
    r = run_lab("--config", str(LAB), "--check", "--simulate")
    assert r.returncode == 0, r.stderr
    assert "is valid; robots ['jetbot1', 'jetbot2', 'jetbot3']" in r.stdout
    assert "driver_jetbot3:" in r.stdout and "motors_jetbot1:" in r.stdout and "tracker:" not in r.stdout
    bad = tmp_path / "bad.yaml"
    bad.write_bytes(b"\x00\x01\x02\xff binary")
    for path in (bad, tmp_path / "missing.yaml", tmp_path):
        r = run_lab("--config", str(path))
        assert r.returncode == 2, (path, r.stdout, r.stderr)
        assert r.stderr.startswith("formation-lab: error: ") and r.stderr.count("\n") == 1, r.stderr
        assert "Traceback" not in r.stderr
