"""The ROS parameter files under config/ros/ document exactly the nodes' parameters and defaults, and the
scripts read them (``--params-file``), with an error naming a bad parameter."""

from __future__ import annotations

import subprocess
import time

import pytest
import yaml

from formation_msgs_py.runtime import settings_parameters
from formation_planner.ros.settings import PlannerNodeSettings, SimNodeSettings
from jetbot_driver.settings import DriverSettings, MotorsNodeSettings

from .conftest import REPO, Procs, ros_env, script, wait_until


def flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


@pytest.mark.parametrize(
    ("name", "cls"),
    [
        ("driver", DriverSettings),
        ("motors", MotorsNodeSettings),
        ("planner", PlannerNodeSettings),
        ("sim", SimNodeSettings),
    ],
)
def test_parameter_file_lists_every_parameter_with_its_default(name, cls):
    data = yaml.safe_load((REPO / "config" / "ros" / f"{name}.yaml").read_text())
    values = flatten(data["/**"]["ros__parameters"])
    defaults = {k: v for k, (v, _) in settings_parameters(cls).items()}
    assert set(values) == set(defaults)
    for k, v in defaults.items():
        assert values[k] == v, f"{name}.yaml: {k} is {values[k]!r}, the default is {v!r}"


def live_marks(name: str) -> dict[str, bool]:
    """``{parameter: marked (live)}`` of each value line of config/ros/<name>.yaml."""
    import re

    key = re.compile(r"^(\s*)([A-Za-z_][A-Za-z0-9_]*):(.*)$")
    out: dict[str, bool] = {}
    stack: list[tuple[int, str]] = []
    for line in (REPO / "config" / "ros" / f"{name}.yaml").read_text().splitlines():
        m = key.match(line)
        if not m:
            continue
        indent, k, rest = len(m.group(1)), m.group(2), m.group(3)
        while stack and stack[-1][0] >= indent:
            stack.pop()
        path = [p for _, p in stack if p != "ros__parameters"]
        stack.append((indent, k))
        if rest.split("#")[0].strip():
            out[".".join([*path, k])] = "(live)" in rest
    return out


@pytest.mark.parametrize(
    ("name", "module", "cls"),
    [
        ("driver", "jetbot_driver.node", DriverSettings),
        ("motors", "jetbot_driver.motors_node", MotorsNodeSettings),
        ("planner", "formation_planner.ros.planner_node", PlannerNodeSettings),
        ("sim", "formation_planner.ros.sim_node", SimNodeSettings),
    ],
)
def test_parameter_files_mark_exactly_the_live_parameters(name, module, cls):
    import importlib

    from formation_msgs_py.runtime import SettingsParameters

    live = SettingsParameters(cls, importlib.import_module(module).LIVE_PARAMETERS).live
    marks = live_marks(name)
    assert set(marks) == set(settings_parameters(cls))
    assert {k for k, v in marks.items() if v} == live


@pytest.mark.ros
def test_driver_reads_a_params_file_and_overrides(procs: Procs):
    procs.start(
        "driver",
        [script("jetbot-driver"), "--ros-args", "-r", "__ns:=/pbot", "--params-file",
         str(REPO / "config" / "ros" / "driver.yaml"), "-p", "limits.v_max:=0.12"],
    )  # fmt: skip
    wait_until(lambda: "driver /pbot" in procs.log("driver"), 20.0, "the driver's start-up line")
    assert "limits v [0, 0.12] m/s" in procs.log("driver") and "control 20 Hz" in procs.log("driver")


@pytest.mark.ros
@pytest.mark.parametrize(
    ("cmd", "message"),
    [
        (
            ["jetbot-driver", "--ros-args", "-p", "timeouts.pose_timeout_s:=-1"],
            "parameter timeouts.pose_timeout_s",
        ),
        (
            ["jetbot-motors", "--ros-args", "-p", "motors.backend:=servo"],
            "parameter motors.backend must be one of",
        ),
        (
            ["jetbot-driver", "--ros-args", "-p", "motors.backend:=motorkit"],
            "belong to jetbot-motors now",
        ),
        (["jetbot-motors", "--ros-args", "-p", "cmd_timeout_s:=0"], "parameter cmd_timeout_s"),
        (["formation-planner", "--ros-args", "-p", "scenario_file:=nowhere.yaml"], "scenario_file: no file"),
        (["formation-sim-node", "--ros-args", "-p", "robots:=[jetbot9]"], "unknown robot(s) ['jetbot9']"),
        (["jetbot-driver", "--verbose"], "unexpected arguments ['--verbose']"),
    ],
)
def test_bad_parameters_exit_2_naming_the_parameter(cmd, message):
    t = time.monotonic()
    r = subprocess.run([script(cmd[0]), *cmd[1:]], env=ros_env(), capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and message in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
    assert time.monotonic() - t < 30
