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
    # the accuracy targets, checked here on the figures (not on the benchmark's own flags)
    assert r["clean"]["position_mm"]["p95"] <= 10.0
    assert r["clean"]["detection_rate"] >= 0.99 and r["degraded"]["detection_rate"] >= 0.95
    assert r["clean"]["wrong_detections"] == 0 and r["degraded"]["wrong_detections"] == 0
    # and the flags it prints say the same as the figures
    for t in r["targets"]:
        got = r
        for part in t["metric"].split("."):
            got = got[part]
        op, value = t["target"].split()
        assert t["met"] == (got <= float(value) if op == "<=" else got >= float(value)), t


def test_bench_rejects_bad_arguments(capsys: pytest.CaptureFixture[str]) -> None:
    assert bench.main(["--sequences", "0"]) == 2
    assert capsys.readouterr().err.strip() == "tracker-bench: error: --sequences and --frames must be >= 1"
