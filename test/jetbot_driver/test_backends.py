"""Motor backends (jetbot_driver.backends) with a stand-in for adafruit_motorkit.MotorKit."""

from __future__ import annotations

import sys

import pytest

from jetbot_driver.backends import DriverError, MotorKitBackend, NullBackend, make_backend
from jetbot_driver.kinematics import wheel_throttles
from jetbot_driver.settings import MotorSettings


class FakeMotor:
    def __init__(self) -> None:
        self.throttle: float | None = None


class FakeKit:
    def __init__(self) -> None:
        for i in range(1, 5):
            setattr(self, f"motor{i}", FakeMotor())


def test_motorkit_backend_drives_the_configured_channels_and_stops():
    s = MotorSettings(backend="motorkit", left_channel=3, right_channel=4)
    kit = FakeKit()
    b = MotorKitBackend(s, kit=kit)
    assert kit.motor3.throttle == 0.0 and kit.motor4.throttle == 0.0  # stopped on start
    b.drive(0.2, 0.5)
    expected = wheel_throttles(0.2, 0.5, s.geometry, s.max_wheel_speed_radps)
    assert (kit.motor3.throttle, kit.motor4.throttle) == pytest.approx(expected)
    assert kit.motor1.throttle is None  # untouched
    b.close()
    assert kit.motor3.throttle == 0.0 and kit.motor4.throttle == 0.0


def test_motorkit_without_the_package_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "adafruit_motorkit", None)
    with pytest.raises(DriverError, match=r"formation-stack\[jetbot\]"):
        make_backend(MotorSettings(backend="motorkit"))


def test_null_backend_keeps_the_throttles():
    b = make_backend(MotorSettings())
    assert isinstance(b, NullBackend)
    b.drive(0.1, 0.0)
    assert b.throttles[0] > 0 and not b.stopped
    b.stop()
    assert b.throttles == (0.0, 0.0) and b.stopped


def test_the_driver_and_the_motors_node_need_no_solver_stack():
    """A JetBot installs the core dependencies and rclpy only: the driver and the motors node must import
    without scipy, highspy, osqp, matplotlib, OpenCV or rosbags, and without the planner."""
    import subprocess

    pytest.importorskip("rclpy", reason="rclpy (the ros extra) is not installed")
    code = (
        "import sys\n"
        "for m in ('scipy', 'highspy', 'osqp', 'matplotlib', 'cv2', 'rosbags', 'PIL'):\n"
        "    sys.modules[m] = None\n"
        "import jetbot_driver.node, jetbot_driver.cli, jetbot_driver.motors_node, jetbot_driver.motors_cli\n"
        "from formation_planner.config import from_mapping\n"
        "from jetbot_driver.settings import DriverSettings, MotorsNodeSettings\n"
        "s = from_mapping(DriverSettings, {'limits': {'v_max': 0.25}}, 'p')\n"
        "assert s.limits.v_max == 0.25\n"
        "m = from_mapping(MotorsNodeSettings, {'cmd_timeout_s': 0.3, 'motors': {'backend': 'none'}}, 'p')\n"
        "assert m.cmd_timeout_s == 0.3\n"
        "assert 'formation_planner.planner' not in sys.modules\n"
        "assert 'formation_planner.milp' not in sys.modules\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr


def test_the_motor_gate_backends_and_motors_off_need_neither_numpy_nor_ros():
    """The decisions that zero the wheels, the HAT backend and ``jetbot-motors-off`` import nothing heavy
    (numpy only comes in with rclpy's message packages)."""
    import subprocess

    code = (
        "import sys\n"
        "for m in ('numpy', 'rclpy', 'scipy', 'yaml'):\n"
        "    sys.modules[m] = None\n"
        "import jetbot_driver.motors, jetbot_driver.backends, jetbot_driver.health\n"
        "import jetbot_driver.motors_cli\n"
        "from jetbot_driver.motors import MotorGate\n"
        "assert MotorGate(0.25).on_command(0.1, 0.0, 1.0) is not None\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
