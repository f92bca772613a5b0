"""End-to-end check of the intrinsic calibration on frames made elsewhere.

A camera with known intrinsics and lens distortion (:data:`TRUE_K`, :data:`TRUE_D`: a 1920x1080 lens
with about three times the barrel distortion of the shipped synthetic camera) is simulated by the
independent renderer (:mod:`independent_render`: inverse mapping through ``cv2.projectPoints``, none
of the tracker's camera code). Then, through the console scripts, as a lab would:

1. ``overhead-calibrate-intrinsics`` on rendered views of a 7 x 5 ChArUco board (40 mm squares, 30 mm
   DICT_5X5_100 markers) writes ``recovered.yaml``;
2. for the recovered file and for a file of the true intrinsics: ``overhead-calibrate`` solves the
   camera pose from a rendered frame of the floor markers, and ``overhead-tracker --offline`` tracks the
   robots in rendered overhead frames (four robots at random poses, markers 100 mm above the floor);
3. the tracked positions are compared with the rendered ones (the truth this module drew).

Run ``python test/overhead_tracker/intrinsics_e2e.py [--views 24] [--frames 12]`` for the figures;
``test_tracker_intrinsics.py`` asserts the issue's targets on the same measurement.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

_HERE = Path(__file__).resolve().parent
if str(_HERE) not in sys.path:
    sys.path.insert(0, str(_HERE))

import cv2  # noqa: E402
import numpy as np  # noqa: E402
import yaml  # noqa: E402
from independent_render import (  # noqa: E402
    Patch,
    PlaneRenderer,
    RayMap,
    board_patch,
    charuco_texture,
    marker_texture,
    view_poses,
    world_patch,
)

from overhead_tracker.calibration import load_camera_pose  # noqa: E402
from overhead_tracker.camera import CameraModel, load_camera, save_camera  # noqa: E402
from overhead_tracker.cli import calibrate as cli_calibrate  # noqa: E402
from overhead_tracker.cli import calibrate_intrinsics as cli_intrinsics  # noqa: E402
from overhead_tracker.cli import tracker as cli_tracker  # noqa: E402
from overhead_tracker.config import load_arena, load_robots  # noqa: E402
from overhead_tracker.intrinsics import BoardSpec  # noqa: E402

REPO = _HERE.parents[1]
CONFIG = REPO / "config" / "tracker"

#: The simulated lab camera: 1920x1080, f ~ 958 px, barrel distortion (plumb_bob).
WIDTH, HEIGHT = 1920, 1080
TRUE_K = np.array([[958.4, 0.0, 967.3], [0.0, 956.9, 531.6], [0.0, 0.0, 1.0]])
TRUE_D = np.array([-0.118, 0.031, 0.0006, -0.0004, -0.0025])
BOARD = BoardSpec(7, 5, 0.04, 0.03, "DICT_5X5_100")


def _run_cli(main: Any, argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return int(rc), out.getvalue(), err.getvalue()


def render_calibration_views(
    rays: RayMap, folder: Path, n_views: int, seed: int, spec: BoardSpec = BOARD
) -> list[Path]:
    """``n_views`` PNG views of the board (the four image corners first), returns their paths."""
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    px_per_m = 8000.0
    tex, margin = charuco_texture(
        spec.board(), (spec.squares_x, spec.squares_y), spec.square_size_m, px_per_m, 0.5
    )
    size = (spec.squares_x * spec.square_size_m, spec.squares_y * spec.square_size_m)
    renderer = PlaneRenderer(rays)
    paths = []
    for i, (r_b, t_b) in enumerate(view_poses(rays, size, n_views, rng)):
        img = renderer.blank(float(rng.uniform(90, 140)))
        renderer.draw(
            img, board_patch(tex, spec.square_size_m / round(spec.square_size_m * px_per_m), margin, r_b, t_b)
        )
        p = folder / f"view_{i:03d}.png"
        cv2.imwrite(str(p), renderer.finish(img, rng))
        paths.append(p)
    return paths


def _floor_texture(
    extent: tuple[tuple[float, float], tuple[float, float]], rng: np.random.Generator
) -> tuple[Any, float, tuple[float, float]]:
    (x0, x1), (y0, y1) = extent
    texel = 0.004
    w, h = round((x1 - x0) / texel), round((y1 - y0) / texel)
    noise = cv2.GaussianBlur(rng.standard_normal((h, w)).astype(np.float32), (0, 0), 2.0)
    tex = (105.0 + 10.0 * noise / max(float(noise.std()), 1e-6)).astype(np.float32)
    return tex, texel, ((x0 + x1) / 2, (y0 + y1) / 2)


def render_overhead(
    rays: RayMap, folder: Path, n_frames: int, seed: int
) -> tuple[Path, list[Path], list[dict[str, tuple[float, float, float]]]]:
    """A frame of the floor markers, and ``n_frames`` frames of the four robots at random poses.

    The camera hangs where ``config/tracker/calibration_synthetic.yaml`` puts it (3.2 m above the
    floor); arena and robots are the shipped ``arena.yaml`` and ``robots.yaml``.
    """
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    arena = load_arena(CONFIG / "arena.yaml")
    robots = load_robots(CONFIG / "robots.yaml")
    pose = load_camera_pose(CONFIG / "calibration_synthetic.yaml")
    r_wc, _ = cv2.Rodrigues(np.asarray(pose.rvec, dtype=np.float64))
    t_wc = np.asarray(pose.tvec, dtype=np.float64)
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, arena.dictionary))
    cells = dictionary.markerSize + 2
    renderer = PlaneRenderer(rays)
    assert arena.extent_m is not None
    floor_tex, texel, centre = _floor_texture(arena.extent_m, rng)
    fh, fw = floor_tex.shape
    base = renderer.blank(105.0)
    floor_tl_w = np.array([centre[0] - fw * texel / 2, centre[1] + fh * texel / 2, 0.0])
    floor = Patch(
        floor_tex,
        r_wc @ floor_tl_w + t_wc,
        r_wc @ np.array([texel, 0.0, 0.0]),
        r_wc @ np.array([0.0, -texel, 0.0]),
    )
    renderer.draw(base, floor)
    for m in arena.floor_markers:
        tex = marker_texture(dictionary, m.marker_id, cells, 16)
        side = m.size_m * (cells + 2) / cells
        renderer.draw(base, world_patch(tex, r_wc, t_wc, m.center_m, 0.0, 0.0, side))
    floor_path = folder / "floor.png"
    cv2.imwrite(str(floor_path), renderer.finish(base.copy(), rng))
    frames, truths = [], []
    for k in range(n_frames):
        truth: dict[str, tuple[float, float, float]] = {}
        for r in robots.robots:
            for _ in range(1000):
                x, y = float(rng.uniform(-2.9, 2.9)), float(rng.uniform(-1.35, 1.35))
                if all(math.hypot(x - a, y - b) >= 0.35 for a, b, _ in truth.values()):
                    break
            truth[r.robot_id] = (x, y, float(rng.uniform(-math.pi, math.pi)))
        img = base.copy()
        for r in robots.robots:
            x, y, th = truth[r.robot_id]
            tex = marker_texture(dictionary, r.marker_id, cells, 12)
            side = r.marker_size_m * (cells + 2) / cells
            renderer.draw(img, world_patch(tex, r_wc, t_wc, (x, y), r.marker_height_m, th, side))
        p = folder / f"frame_{k:03d}.png"
        cv2.imwrite(str(p), renderer.finish(img, rng))
        frames.append(p)
        truths.append(truth)
    return floor_path, frames, truths


def _stats(v: list[float]) -> dict[str, float | None]:
    if not v:
        return {"median": None, "p95": None, "max": None, "n": 0}
    a = np.asarray(v)
    return {
        "median": float(np.median(a)),
        "p95": float(np.percentile(a, 95)),
        "max": float(a.max()),
        "n": len(v),
    }


def track_with(
    camera_file: Path, floor: Path, frames_glob: str, truths: list[Any], work: Path, tag: str
) -> dict[str, Any]:
    """``overhead-calibrate``, then ``overhead-tracker --offline``, with ``camera_file``; errors vs truth."""
    cal = work / f"cal_{tag}.yaml"
    rc, _, err = _run_cli(
        cli_calibrate.main,
        [
            "--camera",
            str(camera_file),
            "--arena",
            str(CONFIG / "arena.yaml"),
            "--image",
            str(floor),
            "--out",
            str(cal),
        ],
    )
    if rc != 0:
        raise RuntimeError(f"overhead-calibrate with {camera_file.name} failed: {err}")
    cal_data = yaml.safe_load(cal.read_text())
    poses = work / f"poses_{tag}.jsonl"
    rc, _, err = _run_cli(
        cli_tracker.main,
        [
            "--offline", "--images", frames_glob, "--camera", str(camera_file),
            "--arena", str(CONFIG / "arena.yaml"), "--robots", str(CONFIG / "robots.yaml"),
            "--calibration", str(cal), "--out", str(poses),
        ],
    )  # fmt: skip
    if rc != 0:
        raise RuntimeError(f"overhead-tracker --offline with {camera_file.name} failed: {err}")
    pos_mm, head_deg, missing = [], [], 0
    for rec, truth in zip((json.loads(line) for line in poses.read_text().splitlines()), truths, strict=True):
        for rid, (x, y, th) in truth.items():
            p = rec["poses"].get(rid)
            if p is None:
                missing += 1
                continue
            pos_mm.append(1000.0 * math.hypot(p[0] - x, p[1] - y))
            head_deg.append(abs(math.degrees(math.remainder(p[2] - th, 2 * math.pi))))
    true_centre = load_camera_pose(CONFIG / "calibration_synthetic.yaml").center_world
    return {
        "floor_reprojection_rms_px": cal_data["reprojection_rms_px"],
        "floor_rms_mm": cal_data["floor_rms_mm"],
        "camera_centre_error_mm": 1000.0
        * float(np.linalg.norm(np.asarray(cal_data["camera_center_m"]) - true_centre)),
        "position_mm": _stats(pos_mm),
        "heading_deg": _stats(head_deg),
        "robot_frames": sum(len(t) for t in truths),
        "missing": missing,
    }


def run_e2e(work: Path, n_views: int = 24, n_frames: int = 12, seed: int = 1) -> dict[str, Any]:
    """Render, calibrate, track; every figure of the check (see the module docstring)."""
    t0 = time.perf_counter()
    rays = RayMap(TRUE_K, TRUE_D, WIDTH, HEIGHT, supersample=2)
    views = render_calibration_views(rays, work / "calib", n_views, seed)
    recovered = work / "recovered.yaml"
    rc, out, err = _run_cli(
        cli_intrinsics.main,
        [
            "--images", str(work / "calib" / "*.png"),
            "--squares", str(BOARD.squares_x), str(BOARD.squares_y),
            "--square-size", str(BOARD.square_size_m), "--marker-size", str(BOARD.marker_size_m),
            "--dictionary", BOARD.dictionary, "--out", str(recovered), "--quiet",
        ],
    )  # fmt: skip
    if rc != 0:
        raise RuntimeError(f"overhead-calibrate-intrinsics failed ({rc}): {err}\n{out}")
    true_file = work / "true.yaml"
    save_camera(
        true_file,
        CameraModel("true", WIDTH, HEIGHT, tuple(TRUE_K.ravel()), "plumb_bob", tuple(TRUE_D)),
        "the simulated camera's true intrinsics",
    )
    cam = load_camera(recovered)
    k = cam.K
    floor, _, truths = render_overhead(rays, work / "overhead", n_frames, seed + 1)
    glob = str(work / "overhead" / "frame_*.png")
    res = {
        "ray_map_max_residual_px": rays.max_residual_px,
        "views": len(views),
        "calibration_report": out,
        "rms_px": _rms_from_report(out),
        "error_pct": {
            "fx": 100.0 * (k[0, 0] / TRUE_K[0, 0] - 1.0),
            "fy": 100.0 * (k[1, 1] / TRUE_K[1, 1] - 1.0),
            "cx": 100.0 * (k[0, 2] / TRUE_K[0, 2] - 1.0),
            "cy": 100.0 * (k[1, 2] / TRUE_K[1, 2] - 1.0),
        },
        "recovered": {"K": k.tolist(), "D": list(cam.distortion)},
        "true": {"K": TRUE_K.tolist(), "D": TRUE_D.tolist()},
        "tracking_true": track_with(true_file, floor, glob, truths, work, "true"),
        "tracking_recovered": track_with(recovered, floor, glob, truths, work, "recovered"),
    }
    res["wall_time_s"] = time.perf_counter() - t0
    return res


def _rms_from_report(report: str) -> float:
    for line in report.splitlines():
        if "RMS reprojection error" in line and line.startswith("calibration"):
            return float(line.rsplit("error", 1)[1].split()[0])
    raise ValueError("no RMS line in the calibration report")


def format_figures(r: dict[str, Any]) -> str:
    e = r["error_pct"]
    lines = [
        f"intrinsics from {r['views']} rendered ChArUco views "
        f"(ray map residual {r['ray_map_max_residual_px']:.1e} px):",
        f"  RMS reprojection error {r['rms_px']:.4f} px",
        f"  error vs truth: fx {e['fx']:+.3f} %  fy {e['fy']:+.3f} %  "
        f"cx {e['cx']:+.3f} %  cy {e['cy']:+.3f} %",
        f"  recovered D {np.round(r['recovered']['D'], 5).tolist()}  (true {r['true']['D']})",
        "tracking (overhead-calibrate + overhead-tracker --offline on rendered frames), position error mm:",
    ]
    for tag in ("true", "recovered"):
        t = r[f"tracking_{tag}"]
        p, h = t["position_mm"], t["heading_deg"]
        lines.append(
            f"  {tag:9s} intrinsics: median {p['median']:.2f}  p95 {p['p95']:.2f}  max {p['max']:.2f} mm; "
            f"heading median {h['median']:.2f} deg; missing {t['missing']}/{t['robot_frames']}; "
            f"camera pose: floor RMS {t['floor_reprojection_rms_px']:.3f} px, centre off by "
            f"{t['camera_centre_error_mm']:.1f} mm"
        )
    lines.append(f"wall time {r['wall_time_s']:.1f} s")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--views", type=int, default=24)
    p.add_argument("--frames", type=int, default=12)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--keep", help="keep the rendered files in this directory")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(args.keep) if args.keep else Path(tmp)
        r = run_e2e(work, args.views, args.frames, args.seed)
    print(format_figures(r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
