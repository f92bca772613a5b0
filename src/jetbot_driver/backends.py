"""Motor backends of ``jetbot-motors``: the JetBot's Adafruit motor HAT, or none (no numpy, no ROS).

Entry points
------------
:class:`MotorBackend`
    ``drive(v, omega)``, ``stop()``, ``close()``; ``throttles``: the last ``(left, right)`` set.
:class:`NullBackend`
    Drives nothing; remembers the last throttles (tests, and a motors node without a HAT).
:class:`MotorKitBackend`
    ``adafruit_motorkit.MotorKit`` over I2C (the ``[jetbot]`` extra), differential-drive kinematics of
    :mod:`jetbot_driver.kinematics`.
:func:`make_backend`
    The backend named by :class:`~jetbot_driver.motor_settings.MotorSettings`.
:func:`zero_hat`
    Every channel of the motor HAT at throttle 0, once (``jetbot-motors-off``).
"""

from __future__ import annotations

from typing import Any, Protocol

from .kinematics import wheel_throttles
from .motor_settings import MotorSettings


class DriverError(RuntimeError):
    """The driver or the motors node cannot start (e.g. its motor backend is missing); the message says
    what to do."""


class MotorBackend(Protocol):
    name: str
    throttles: tuple[float, float]

    def drive(self, v: float, omega: float) -> None: ...

    def stop(self) -> None: ...

    def close(self) -> None: ...


class NullBackend:
    """No motors: keeps the throttles it would have set."""

    name = "none"

    def __init__(self, settings: MotorSettings | None = None) -> None:
        self.settings = settings or MotorSettings()
        self.throttles: tuple[float, float] = (0.0, 0.0)
        self.stopped = True

    def drive(self, v: float, omega: float) -> None:
        s = self.settings
        self.throttles = wheel_throttles(
            v, omega, s.geometry, s.max_wheel_speed_radps, s.left_scale, s.right_scale, s.min_throttle
        )
        self.stopped = self.throttles == (0.0, 0.0)

    def stop(self) -> None:
        self.throttles = (0.0, 0.0)
        self.stopped = True

    def close(self) -> None:
        self.stop()


class MotorKitBackend:
    """The JetBot's motor HAT (PCA9685 + TB6612) through ``adafruit-circuitpython-motorkit``."""

    name = "motorkit"

    def __init__(self, settings: MotorSettings, kit: Any | None = None) -> None:
        self.settings = settings
        if kit is None:
            kit = open_motorkit(settings.i2c_address)
        self._left = getattr(kit, f"motor{settings.left_channel}")
        self._right = getattr(kit, f"motor{settings.right_channel}")
        self.throttles: tuple[float, float] = (0.0, 0.0)
        self.stop()

    def drive(self, v: float, omega: float) -> None:
        s = self.settings
        tl, tr = wheel_throttles(
            v, omega, s.geometry, s.max_wheel_speed_radps, s.left_scale, s.right_scale, s.min_throttle
        )
        self._left.throttle = tl
        self._right.throttle = tr
        self.throttles = (tl, tr)

    def stop(self) -> None:
        self._left.throttle = 0.0
        self._right.throttle = 0.0
        self.throttles = (0.0, 0.0)

    def close(self) -> None:
        self.stop()


def open_motorkit(i2c_address: int) -> Any:
    """``adafruit_motorkit.MotorKit(address=i2c_address)``; raises DriverError saying what is missing."""
    try:
        from adafruit_motorkit import MotorKit
    except ImportError as ex:
        raise DriverError(
            "motors.backend is 'motorkit' but adafruit-circuitpython-motorkit is not installed: "
            "pip install 'formation-stack[jetbot]' (or set motors.backend:=none)"
        ) from ex
    try:
        return MotorKit(address=i2c_address)
    except Exception as ex:  # no I2C bus, no HAT at that address...
        raise DriverError(f"cannot open the motor HAT at I2C address {i2c_address:#x}: {ex}") from ex


#: Channels of the motor HAT (``MotorKit.motor1`` .. ``motor4``).
HAT_CHANNELS = (1, 2, 3, 4)


def zero_hat(i2c_address: int, kit: Any | None = None) -> list[int]:
    """Set every DC-motor channel of the HAT at ``i2c_address`` to throttle 0; returns the channels set.

    Raises
    ------
    DriverError
        When the motor HAT package is missing or the HAT cannot be opened.
    """
    if kit is None:
        kit = open_motorkit(i2c_address)
    done = []
    for ch in HAT_CHANNELS:
        motor = getattr(kit, f"motor{ch}", None)
        if motor is not None:
            motor.throttle = 0.0
            done.append(ch)
    return done


def make_backend(settings: MotorSettings) -> MotorBackend:
    """The backend ``settings.backend`` names (``none`` or ``motorkit``)."""
    if settings.backend == "motorkit":
        return MotorKitBackend(settings)
    return NullBackend(settings)
