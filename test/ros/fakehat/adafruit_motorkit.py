"""A stand-in for ``adafruit_motorkit`` (the JetBot's motor HAT) for tests of the processes that drive it.

Put this directory on ``PYTHONPATH`` and set ``FAKE_HAT_LOG`` to a file: every throttle written to a
channel appends a line ``<CLOCK_MONOTONIC s> <channel> <throttle>`` (the clock is shared by every
process of the machine, so the test can compare it with its own ``time.monotonic()``).
"""

from __future__ import annotations

import os
import time


def _log(line: str) -> None:
    path = os.environ.get("FAKE_HAT_LOG")
    if path:
        with open(path, "a") as f:
            f.write(line + "\n")


class _Motor:
    def __init__(self, channel: int) -> None:
        self.channel = channel
        self._throttle: float | None = None

    @property
    def throttle(self) -> float | None:
        return self._throttle

    @throttle.setter
    def throttle(self, value: float | None) -> None:
        self._throttle = value
        _log(f"{time.monotonic():.6f} {self.channel} {value}")


class MotorKit:
    def __init__(self, address: int = 0x60) -> None:
        if os.environ.get("FAKE_HAT_MISSING"):
            raise OSError(f"[Errno 121] Remote I/O error (no device at {address:#x})")
        self.address = address
        _log(f"{time.monotonic():.6f} open {address}")
        for ch in (1, 2, 3, 4):
            setattr(self, f"motor{ch}", _Motor(ch))
