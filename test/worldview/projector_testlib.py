"""The synthetic lab of the projector tests (:mod:`floor_projector.synthetic`) on the repository's
config/tracker files."""

from __future__ import annotations

from pathlib import Path

from floor_projector.synthetic import SyntheticLab, errors_against_truth, make_projector, synthetic_lab

REPO = Path(__file__).resolve().parents[2]
TRACKER = REPO / "config" / "tracker"


def make_lab(seed: int = 1) -> SyntheticLab:
    return synthetic_lab(TRACKER, seed)


__all__ = ["TRACKER", "errors_against_truth", "make_lab", "make_projector"]
