"""``tracker-bench`` on a tiny run: the accuracy figures it reports are right (timing is never asserted)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from overhead_tracker import bench


def test_bench_reports_accuracy_and_the_homography_gap(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "bench.json"
    assert bench.main(["--sequences", "1", "--frames", "4", "--seed", "5", "--json", str(out)]) == 0
    table = capsys.readouterr().out
    assert "floor homography error median (mm)" in table and "targets:" in table
    r = json.loads(out.read_text())
    assert r["frames_per_condition"] == 4 and r["clean"]["robot_frames"] == 16
    assert r["calibration"]["camera_center_error_mm"] < 3.0
    for cond in ("clean", "degraded"):
        assert r[cond]["position_mm"]["median"] < 2.0
        assert r[cond]["heading_deg"]["median"] < 1.0
        # Ignoring the 10 cm marker height costs centimetres: the reason the tracker intersects at height.
        assert r[cond]["homography_position_mm"]["median"] > 10.0
    accuracy = {
        t["metric"]: t["met"] for t in r["targets"] if "position" in t["metric"] or "heading" in t["metric"]
    }
    assert accuracy and all(accuracy.values())


def test_bench_rejects_bad_arguments(capsys: pytest.CaptureFixture[str]) -> None:
    assert bench.main(["--sequences", "0"]) == 2
    assert capsys.readouterr().err.strip() == "tracker-bench: error: --sequences and --frames must be >= 1"
