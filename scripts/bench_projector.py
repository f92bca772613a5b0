"""Accuracy of the projector calibration on rendered frames (the synthetic lab of the tests).

Usage::

    python scripts/bench_projector.py [--seeds 1 2 3] [--json out.json]

For each seed (floor texture, sensor noise): the tracker's synthetic camera solves its pose from the
floor markers (as ``overhead-calibrate``), the camera's view of the projected ArUco pattern is rendered
through the true floor -> projector homography (:func:`floor_projector.synthetic.camera_view_of_projection`),
the homography is solved (:func:`floor_projector.homography.solve_homography`) and compared with the
truth over the lit part of the 7 m x 3 m arena (every 5 cm): projector pixels (where a floor point is
drawn) and millimetres on the floor (where a projector pixel lands). Prints one line per seed and a
JSON summary.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from floor_projector.homography import solve_homography
from floor_projector.synthetic import errors_against_truth, synthetic_lab
from overhead_tracker.detection import MarkerDetector

TRACKER = Path(__file__).resolve().parents[1] / "config" / "tracker"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    p.add_argument("--json")
    args = p.parse_args()
    rows = []
    for seed in args.seeds:
        t0 = time.perf_counter()
        lab = synthetic_lab(TRACKER, seed)
        dets = MarkerDetector(lab.pattern.dictionary).detect(lab.frame)
        cal = solve_homography(lab.camera, lab.solved_camera_pose, dets, lab.pattern)
        e = errors_against_truth(cal.homography, lab.truth)
        row = {
            "seed": seed,
            "markers_used": len(cal.markers_used),
            "markers_rejected": list(cal.markers_rejected),
            "fit_rms_px": round(cal.rms_px, 3),
            "fit_floor_rms_mm": round(cal.floor_rms_mm, 3),
            **{k: round(v, 3) for k, v in e.items()},
            "wall_s": round(time.perf_counter() - t0, 2),
        }
        rows.append(row)
        print(
            f"seed {seed}: {row['markers_used']} markers; vs truth over {e['points']} lit arena points: "
            f"{e['px_rms']:.3f} px RMS, {e['px_max']:.3f} px max; "
            f"{e['mm_rms']:.2f} mm RMS, {e['mm_max']:.2f} mm max"
        )
    print(json.dumps(rows, indent=1))
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
