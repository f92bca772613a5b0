"""The robot's systemd units (config/systemd/): what they run, and that systemd accepts them."""

from __future__ import annotations

import configparser
import getpass
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
UNITS = REPO / "config" / "systemd"
CHECKOUT = "/home/jetbot/formation-stack"


def unit(name: str) -> configparser.ConfigParser:
    c = configparser.ConfigParser(strict=False, interpolation=None)
    c.optionxform = str  # type: ignore[assignment,method-assign]
    c.read_string((UNITS / name).read_text())
    return c


def test_the_motors_unit_restarts_on_failure_and_always_ends_with_the_motors_off():
    s = unit("jetbot-motors@.service")["Service"]
    assert s["Restart"] == "on-failure"
    assert s["ExecStopPost"] == f"{CHECKOUT}/.venv/bin/jetbot-motors-off"
    assert "jetbot-motors --ros-args -r __ns:=/%i" in s["ExecStart"]
    assert "--params-file config/ros/motors.yaml" in s["ExecStart"]
    assert "-p motors.backend:=motorkit" in s["ExecStart"]
    d = unit("jetbot-driver@.service")
    assert d["Service"]["Restart"] == "on-failure"
    assert (
        "jetbot-driver --ros-args -r __ns:=/%i --params-file config/ros/driver.yaml"
        in d["Service"]["ExecStart"]
    )
    assert (
        "jetbot-motors@%i.service" in d["Unit"]["After"] and "jetbot-motors@%i.service" in d["Unit"]["Wants"]
    )
    # what they run exists: the entry points and the parameter files
    from importlib.metadata import entry_points

    scripts = {e.name for e in entry_points(group="console_scripts")}
    assert {"jetbot-motors", "jetbot-motors-off", "jetbot-driver"} <= scripts
    assert (REPO / "config" / "ros" / "motors.yaml").is_file() and (
        REPO / "config" / "ros" / "driver.yaml"
    ).is_file()
    env = (UNITS / "formation-stack.env").read_text()
    assert "ROS_DOMAIN_ID=" in env and "RMW_IMPLEMENTATION=rmw_fastrtps_cpp" in env


@pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="systemd-analyze is not installed")
def test_systemd_accepts_the_units(tmp_path: Path):
    """``systemd-analyze verify`` on the units, with this checkout and user in place of the JetBot's."""
    venv = REPO / ".venv" / "bin"
    if not (venv / "jetbot-motors-off").exists():
        pytest.skip("the .venv of this checkout is not installed")
    for name in ("jetbot-motors@.service", "jetbot-driver@.service"):
        text = (UNITS / name).read_text().replace(CHECKOUT, str(REPO))
        text = text.replace("User=jetbot", f"User={getpass.getuser()}").replace(
            "SupplementaryGroups=i2c\n", ""
        )
        (tmp_path / name).write_text(text)
    r = subprocess.run(
        [
            "systemd-analyze",
            "verify",
            "--man=no",
            "jetbot-motors@jetbot1.service",
            "jetbot-driver@jetbot1.service",
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0 and not r.stderr.strip() and not r.stdout.strip(), r.stderr
