"""Shared test set-up: headless plotting, and DDS isolation for any test that starts ROS nodes."""

from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")
# One DDS domain per test session (pid-derived), discovery on this host only, so that concurrent
# test runs and stray nodes elsewhere cannot cross-talk.
os.environ.setdefault("ROS_DOMAIN_ID", str(5 + os.getpid() % 90))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
