"""The CCILQ tests import their helpers (ccilq_testlib.py) by name: put this directory on sys.path
(with --import-mode=importlib pytest does not)."""

from __future__ import annotations

import sys
from pathlib import Path

_HERE = str(Path(__file__).resolve().parent)
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)
