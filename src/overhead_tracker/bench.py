"""``tracker-bench``: accuracy, detection rate and latency of the tracker on rendered sequences.

Four robots drive at random (unicycle, up to 0.5 m/s and 1.5 rad/s, never closer than 0.3 m) over the
6 m x 3 m robot area of the 7 m x 3 m floor, seen by the synthetic 1920x1080 camera 3.2 m above it
(80 mm markers, 100 mm high). The camera pose is first solved from the floor markers of a clean
frame (as ``overhead-calibrate`` does) and then kept fixed. Every sequence is tracked twice over:
once clean and once degraded (motion blur of the moving robots over a 20 ms exposure, 1.5 px camera
shake, Gaussian noise, lighting gradient and per-frame gain/offset jitter). Reported:

* position error (median, p95, max; mm) and heading error (median, p95; deg), clean and degraded;
* detection rate (robot-frames with a pose within 5 cm of the truth), clean and degraded;
* per-frame latency of :meth:`Tracker.process` with window tracking (median, p95, max; ms), and of a
  whole-frame search for reference;
* the position error of the floor-plane homography baseline (:mod:`overhead_tracker.baseline`) on
  the same corners, overall and at the arena's ends (``|x| > 2.5 m``), where the marker height matters.

Timing depends on the machine's load; the targets are checked here, never in the tests.

Usage::

    tracker-bench [--sequences 16] [--frames 30] [--seed 1] [--json bench.json]

Entry point: :func:`main`; the measurement itself is :func:`run_benchmark`.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._validate import check_writable, write_text
from .baseline import floor_homography, homography_robot_positions
from .calibration import solve_camera_pose
from .detection import MarkerDetector
from .exceptions import TrackerError
from .geometry import angle_difference
from .inputs import Inputs, load_inputs
from .live_config import default_config_dir
from .render import RobotState, SceneRenderer
from .settings import ImageEffects
from .tracker import Tracker

PROG = "tracker-bench"


@dataclass(frozen=True)
class BenchScenario:
    """What the benchmark renders.

    Attributes
    ----------
    area_x_m, area_y_m : (float, float)
        Robot area (marker centres stay inside, less half a marker diagonal), m.
    max_speed_mps, max_turn_radps : float
        Largest speed and turn rate drawn, m/s and rad/s.
    min_separation_m : float
        Robots never come closer than this, m.
    fps : float
        Frame rate of the sequences, Hz.
    degraded : ImageEffects
        The degraded condition.
    edge_x_m : float
        ``|x|`` beyond which a robot counts as at the arena's end, m.
    correct_within_m : float
        A pose further than this from the truth counts as a wrong detection, m.
    """

    area_x_m: tuple[float, float] = (-3.0, 3.0)
    area_y_m: tuple[float, float] = (-1.5, 1.5)
    max_speed_mps: float = 0.5
    max_turn_radps: float = 1.5
    min_separation_m: float = 0.3
    fps: float = 30.0
    degraded: ImageEffects = field(
        default_factory=lambda: ImageEffects(
            exposure_s=0.02,
            motion_blur_px=1.5,
            noise_sigma_dn=4.0,
            gradient_x=0.3,
            gradient_y=-0.2,
            gain_jitter=0.15,
            offset_jitter_dn=10.0,
        )
    )
    edge_x_m: float = 2.5
    correct_within_m: float = 0.05


@dataclass(frozen=True)
class BenchTargets:
    """The issue's targets (checked by the benchmark only, never by timed test assertions).

    Attributes
    ----------
    position_median_mm, position_p95_mm : float
        Clean frames, mm.
    heading_median_deg : float
        Clean frames, deg.
    detection_rate_clean, detection_rate_degraded : float
        Fractions of robot-frames.
    latency_p95_ms : float
        Per-frame latency with window tracking, ms.
    """

    position_median_mm: float = 5.0
    position_p95_mm: float = 10.0
    heading_median_deg: float = 1.0
    detection_rate_clean: float = 0.99
    detection_rate_degraded: float = 0.95
    latency_p95_ms: float = 33.0

    def checks(self) -> tuple[tuple[str, str, float], ...]:
        """``(metric key in the result, comparison, value)`` for every target."""
        return (
            ("clean.position_mm.median", "<=", self.position_median_mm),
            ("clean.position_mm.p95", "<=", self.position_p95_mm),
            ("clean.heading_deg.median", "<=", self.heading_median_deg),
            ("clean.detection_rate", ">=", self.detection_rate_clean),
            ("degraded.detection_rate", ">=", self.detection_rate_degraded),
            ("latency_ms.windows.p95", "<=", self.latency_p95_ms),
        )


class _Robots:
    """Random unicycle motion with wall bounces and no robot closer than ``min_separation_m``."""

    def __init__(
        self, ids: tuple[str, ...], sc: BenchScenario, margin_m: float, rng: np.random.Generator
    ) -> None:
        self.ids = ids
        self.sc = sc
        self.rng = rng
        self.lo = np.array([sc.area_x_m[0] + margin_m, sc.area_y_m[0] + margin_m])
        self.hi = np.array([sc.area_x_m[1] - margin_m, sc.area_y_m[1] - margin_m])
        self.xy = np.zeros((len(ids), 2))
        for i in range(len(ids)):
            for _ in range(1000):
                p = rng.uniform(self.lo, self.hi)
                if all(np.linalg.norm(p - self.xy[j]) >= sc.min_separation_m for j in range(i)):
                    break
            self.xy[i] = p
        self.th = rng.uniform(-math.pi, math.pi, len(ids))
        self.v = rng.uniform(0, sc.max_speed_mps, len(ids))
        self.w = rng.uniform(-sc.max_turn_radps, sc.max_turn_radps, len(ids))

    def step(self, dt: float) -> dict[str, RobotState]:
        sc = self.sc
        for i in range(len(self.ids)):
            if self.rng.random() < dt:  # new command about once a second
                self.v[i] = self.rng.uniform(0, sc.max_speed_mps)
                self.w[i] = self.rng.uniform(-sc.max_turn_radps, sc.max_turn_radps)
            th = self.th[i] + self.w[i] * dt
            p = self.xy[i] + self.v[i] * dt * np.array([math.cos(th), math.sin(th)])
            blocked = any(
                j != i and np.linalg.norm(p - self.xy[j]) < sc.min_separation_m for j in range(len(self.ids))
            )
            if blocked or np.any(p < self.lo) or np.any(p > self.hi):
                self.th[i] = th + math.pi * self.rng.uniform(0.5, 1.5)
                continue
            self.xy[i], self.th[i] = p, th
        return {
            rid: RobotState(
                float(self.xy[i, 0]),
                float(self.xy[i, 1]),
                float(angle_difference(self.th[i], 0.0)),
                float(self.v[i] * math.cos(self.th[i])),
                float(self.v[i] * math.sin(self.th[i])),
                float(self.w[i]),
            )
            for i, rid in enumerate(self.ids)
        }


def _pct(values: list[float] | NDArray[np.float64], q: float) -> float | None:
    return float(np.percentile(values, q)) if len(values) else None


def _summary(values: list[float]) -> dict[str, float | None]:
    return {
        "median": _pct(values, 50),
        "p95": _pct(values, 95),
        "max": float(np.max(values)) if values else None,
        "n": len(values),
    }


def run_benchmark(
    inputs: Inputs,
    true_pose_inputs: Inputs,
    sequences: int,
    frames: int,
    seed: int,
    scenario: BenchScenario | None = None,
) -> dict[str, Any]:
    """Render and track ``sequences`` x ``frames`` frames per condition; return the metrics.

    Parameters
    ----------
    inputs : Inputs
        Camera, arena and robots (``camera_pose`` ignored: it is solved from a rendered frame).
    true_pose_inputs : Inputs
        Same layout, with the true camera pose the renderer uses.
    sequences, frames : int
        Number of sequences and frames per sequence.
    seed : int
    scenario : BenchScenario, optional
    """
    sc = scenario or BenchScenario()
    assert true_pose_inputs.camera_pose is not None
    cam, arena, robots = inputs.camera, inputs.arena, inputs.robots
    renderer = SceneRenderer(cam, true_pose_inputs.camera_pose, arena, robots, inputs.settings.render, seed)
    rng = np.random.default_rng(seed)
    margin = max(r.marker_size_m for r in robots.robots) / math.sqrt(2.0)

    # Calibrate from one clean frame (no robots), as overhead-calibrate would.
    calib_img = renderer.render({})
    det = MarkerDetector(arena.dictionary, inputs.settings.detector)
    calib_dets = det.detect(calib_img)
    cal = solve_camera_pose(cam, arena, calib_dets, inputs.settings.calibration, inputs.settings.detector)
    pose_err_mm = 1000.0 * float(
        np.linalg.norm(cal.pose.center_world - true_pose_inputs.camera_pose.center_world)
    )
    h_undist = floor_homography(cam, arena, calib_dets, undistort=True)
    h_raw = floor_homography(cam, arena, calib_dets, undistort=False)

    s = inputs.settings
    out: dict[str, Any] = {
        "frames_per_condition": sequences * frames,
        "robots": list(robots.ids),
        "camera": {"name": cam.name, "width_px": cam.width_px, "height_px": cam.height_px},
        "calibration": {
            "reprojection_rms_px": cal.errors.rms_px,
            "floor_rms_mm": cal.errors.floor_rms_mm,
            "camera_center_error_mm": pose_err_mm,
        },
    }
    lat_windows: list[float] = []
    lat_full: list[float] = []
    for cond, effects in (("clean", ImageEffects()), ("degraded", sc.degraded)):
        pos: list[float] = []
        head: list[float] = []
        naive: list[float] = []
        naive_raw: list[float] = []
        pos_edge: list[float] = []
        naive_edge: list[float] = []
        seen = wrong = total = 0
        for _ in range(sequences):
            motion = _Robots(robots.ids, sc, margin, rng)
            tracker = Tracker(cam, arena, robots, cal.pose, None, s.detector, s.calibration, s.tracker)
            full = Tracker(
                cam,
                arena,
                robots,
                cal.pose,
                None,
                s.detector,
                s.calibration,
                replace(s.tracker, roi_tracking=False),
            )
            for k in range(frames):
                truth = motion.step(1.0 / sc.fps)
                img = renderer.render(truth, effects)
                res = tracker.process(img)
                if cond == "clean":
                    lat_windows.append(1000.0 * res.processing_s)
                    if k % 3 == 0:
                        lat_full.append(1000.0 * full.process(img).processing_s)
                dets = [d for d in res.detections]
                nv = homography_robot_positions(cam, h_undist, robots, dets, True)
                nr = homography_robot_positions(cam, h_raw, robots, dets, False)
                for rid, t in truth.items():
                    total += 1
                    p = res.poses.get(rid)
                    if p is None:
                        continue
                    e = math.hypot(p.x_m - t.x_m, p.y_m - t.y_m)
                    if e > sc.correct_within_m:
                        wrong += 1
                        continue
                    seen += 1
                    pos.append(1000.0 * e)
                    head.append(abs(math.degrees(float(angle_difference(p.theta_rad, t.theta_rad)))))
                    edge = abs(t.x_m) > sc.edge_x_m
                    if edge:
                        pos_edge.append(1000.0 * e)
                    if rid in nv:
                        en = 1000.0 * math.hypot(nv[rid][0] - t.x_m, nv[rid][1] - t.y_m)
                        naive.append(en)
                        if edge:
                            naive_edge.append(en)
                    if rid in nr:
                        naive_raw.append(1000.0 * math.hypot(nr[rid][0] - t.x_m, nr[rid][1] - t.y_m))
        out[cond] = {
            "position_mm": _summary(pos),
            "heading_deg": _summary(head),
            "detection_rate": seen / total if total else 0.0,
            "wrong_detections": wrong,
            "robot_frames": total,
            "position_mm_at_ends": _summary(pos_edge),
            "homography_position_mm": _summary(naive),
            "homography_position_mm_at_ends": _summary(naive_edge),
            "homography_raw_pixels_position_mm": _summary(naive_raw),
        }
    out["latency_ms"] = {"windows": _summary(lat_windows), "full_frame": _summary(lat_full)}
    out["targets"] = []
    for key, op, value in BenchTargets().checks():
        got: Any = out
        for part in key.split("."):
            got = got[part]
        ok = got is not None and (got <= value if op == "<=" else got >= value)
        out["targets"].append({"metric": key, "target": f"{op} {value:g}", "value": got, "met": bool(ok)})
    return out


def _fmt(v: Any, digits: int = 2) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def format_table(r: dict[str, Any]) -> str:
    """A plain-text table of :func:`run_benchmark`'s result."""
    lines = [
        f"tracker-bench: {r['frames_per_condition']} frames per condition, robots {r['robots']}, "
        f"camera {r['camera']['width_px']}x{r['camera']['height_px']}",
        f"calibration from floor markers: RMS {r['calibration']['reprojection_rms_px']:.3f} px, "
        f"{r['calibration']['floor_rms_mm']:.2f} mm on the floor, camera centre off by "
        f"{r['calibration']['camera_center_error_mm']:.2f} mm",
        "",
        f"{'metric':44s} {'clean':>12s} {'degraded':>12s}",
    ]
    rows = [
        ("position error median (mm)", "position_mm", "median"),
        ("position error p95 (mm)", "position_mm", "p95"),
        ("position error max (mm)", "position_mm", "max"),
        ("position error p95 at |x| > 2.5 m (mm)", "position_mm_at_ends", "p95"),
        ("heading error median (deg)", "heading_deg", "median"),
        ("heading error p95 (deg)", "heading_deg", "p95"),
        ("floor homography error median (mm)", "homography_position_mm", "median"),
        ("floor homography error p95 (mm)", "homography_position_mm", "p95"),
        ("floor homography p95 at |x| > 2.5 m (mm)", "homography_position_mm_at_ends", "p95"),
        ("homography on raw pixels p95 (mm)", "homography_raw_pixels_position_mm", "p95"),
    ]
    for label, key, stat in rows:
        lines.append(f"{label:44s} {_fmt(r['clean'][key][stat]):>12s} {_fmt(r['degraded'][key][stat]):>12s}")
    c, d = r["clean"], r["degraded"]
    lines.append(
        f"{'detection rate (%)':44s} {100 * c['detection_rate']:>12.2f} {100 * d['detection_rate']:>12.2f}"
    )
    lines.append(
        f"{'wrong detections (> 5 cm)':44s} {c['wrong_detections']:>12d} {d['wrong_detections']:>12d}"
    )
    lines.append("")
    for label, key in (("window tracking", "windows"), ("whole-frame search", "full_frame")):
        m = r["latency_ms"][key]
        lines.append(
            f"latency per frame, {label} (ms): median {_fmt(m['median'])}  "
            f"p95 {_fmt(m['p95'])}  max {_fmt(m['max'])}"
        )
    lines += ["", "targets:"]
    for t in r["targets"]:
        v = t["value"]
        shown = _fmt(v, 4 if v is not None and v < 1.5 else 2)
        lines.append(
            f"  {t['metric']:34s} {t['target']:>8s}  got {shown:>10s}  {'met' if t['met'] else 'MISSED'}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``tracker-bench``; returns the exit status (0 even when a target is missed)."""
    cfg = default_config_dir()
    p = argparse.ArgumentParser(
        prog=PROG, description="Benchmark the overhead tracker on rendered sequences."
    )
    p.add_argument("--camera", default=str(cfg / "camera_synthetic.yaml"))
    p.add_argument("--arena", default=str(cfg / "arena.yaml"))
    p.add_argument("--robots", default=str(cfg / "robots.yaml"))
    p.add_argument(
        "--true-pose", default=str(cfg / "calibration_synthetic.yaml"), help="camera pose the renderer uses"
    )
    p.add_argument("--settings", help="optional settings YAML")
    p.add_argument("--sequences", type=int, default=16)
    p.add_argument("--frames", type=int, default=30, help="frames per sequence")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--json", help="write the metrics here")
    args = p.parse_args(argv)
    try:
        if args.sequences < 1 or args.frames < 1:
            raise TrackerError("--sequences and --frames must be >= 1")
        if args.json:
            check_writable(args.json, "--json")
        inputs = load_inputs(args.camera, args.arena, args.robots, None, args.settings)
        truth = load_inputs(args.camera, args.arena, args.robots, args.true_pose, args.settings)
        t0 = time.perf_counter()
        result = run_benchmark(inputs, truth, args.sequences, args.frames, args.seed)
        result["wall_time_s"] = time.perf_counter() - t0
    except TrackerError as ex:
        print(f"{PROG}: error: {ex}", file=sys.stderr)
        return 2
    print(format_table(result))
    if args.json:
        try:
            write_text(args.json, json.dumps(result, indent=2) + "\n")
        except TrackerError as ex:
            print(f"{PROG}: error: {ex}", file=sys.stderr)
            return 2
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
