"""Intrinsic calibration from ChArUco views: known answer on frames made elsewhere, refusals, the board.

The views and overhead frames come from :mod:`independent_render` (inverse mapping through
``cv2.projectPoints``, none of the tracker's camera code); :mod:`intrinsics_e2e` runs the console
scripts on them. The truth compared with is what was rendered.
"""

from __future__ import annotations

import shutil
import struct
import zlib
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
import yaml
from independent_render import PlaneRenderer, RayMap, board_patch, charuco_texture, invert_projection
from intrinsics_e2e import BOARD, HEIGHT, TRUE_D, TRUE_K, WIDTH, run_e2e

from overhead_tracker.camera import camera_from_camera_info, load_camera
from overhead_tracker.cli import calibrate_intrinsics as cli
from overhead_tracker.exceptions import ConfigError
from overhead_tracker.intrinsics import (
    BoardSpec,
    CharucoView,
    ViewDetector,
    measure_coverage,
    run_intrinsic_calibration,
)
from overhead_tracker.settings import IntrinsicsSettings

BOARD_ARGS = [
    "--squares", "7", "5", "--square-size", "0.04", "--marker-size", "0.03", "--dictionary", "DICT_5X5_100",
]  # fmt: skip


@pytest.fixture(scope="module")
def e2e(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """24 rendered board views calibrated, 12 overhead frames tracked with both intrinsics."""
    work = tmp_path_factory.mktemp("intrinsics_e2e")
    r = run_e2e(work, n_views=24, n_frames=12, seed=1)
    r["work"] = work
    return r


def _one_line_error(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("overhead-calibrate-intrinsics: error: "), err
    assert "Traceback" not in err
    return lines[0]


def test_known_answer_calibration_on_rendered_views(e2e: dict[str, Any]) -> None:
    assert e2e["ray_map_max_residual_px"] < 1e-3  # the renderer's rays reproject onto their pixels
    for key, err_pct in e2e["error_pct"].items():
        assert abs(err_pct) <= 0.5, (key, err_pct)  # the target: within 0.5 %
    assert e2e["rms_px"] <= 0.5
    d = np.asarray(e2e["recovered"]["D"])
    assert np.allclose(d[:2], TRUE_D[:2], atol=0.005)  # k1, k2
    assert np.allclose(d[2:4], TRUE_D[2:4], atol=0.001)  # p1, p2
    # the file is the ROS layout the tracker reads, with the figures in its header
    text = (e2e["work"] / "recovered.yaml").read_text()
    assert "# Intrinsic calibration written by overhead-calibrate-intrinsics" in text
    assert "RMS reprojection error" in text
    data = yaml.safe_load(text)
    assert data["distortion_model"] == "plumb_bob" and data["distortion_coefficients"]["cols"] == 5
    assert (data["image_width"], data["image_height"]) == (WIDTH, HEIGHT)
    assert data["projection_matrix"]["rows"] == 3 and data["projection_matrix"]["cols"] == 4
    cam = load_camera(e2e["work"] / "recovered.yaml")
    assert cam.name == "overhead"


def test_recovered_intrinsics_track_as_well_as_the_true_ones(e2e: dict[str, Any]) -> None:
    t, r = e2e["tracking_true"], e2e["tracking_recovered"]
    assert t["missing"] == 0 and r["missing"] == 0
    assert r["position_mm"]["n"] == t["position_mm"]["n"] == 48
    # as good as the true intrinsics: within half a millimetre at the median, one at the p95 ...
    assert r["position_mm"]["median"] <= t["position_mm"]["median"] + 0.5
    assert r["position_mm"]["p95"] <= t["position_mm"]["p95"] + 1.0
    assert r["heading_deg"]["median"] <= t["heading_deg"]["median"] + 0.2
    # ... and far inside the tracker's own targets (median 5 mm, p95 10 mm)
    assert r["position_mm"]["max"] < 3.0


def _copy(paths: list[Path], dest: Path) -> Path:
    dest.mkdir()
    for p in paths:
        shutil.copy(p, dest / p.name)
    return dest


def test_too_few_views_are_refused_and_nothing_is_written(
    e2e: dict[str, Any], tmp_path: Path, capsys: Any
) -> None:
    views = sorted((e2e["work"] / "calib").glob("*.png"))
    d = _copy(views[:6], tmp_path / "few")
    out = tmp_path / "cam.yaml"
    rc = cli.main(["--images", str(d / "*.png"), *BOARD_ARGS, "--out", str(out)])
    cap = capsys.readouterr()
    line = _one_line_error(cap.err)
    assert rc == 2 and not out.exists()
    assert "calibration refused: only 6 usable views of 6 images (needs >= 10)" in line
    assert "REFUSED" in cap.out  # the report still shows what was found


def _central_views(n: int, tmp: Path) -> list[Path]:
    """Board views that keep to the middle of the image (never near a corner)."""
    rays = RayMap(TRUE_K, TRUE_D, WIDTH, HEIGHT, supersample=1, grid_step=16)
    rng = np.random.default_rng(7)
    tex, margin = charuco_texture(BOARD.board(), (7, 5), 0.04, 4000, 0.5)
    renderer = PlaneRenderer(rays)
    tmp.mkdir()
    out = []
    for i in range(n):
        ray = invert_projection(
            np.array([[rng.uniform(0.38, 0.62) * WIDTH, rng.uniform(0.38, 0.62) * HEIGHT]]), TRUE_K, TRUE_D
        )[0]
        a, b = rng.uniform(-0.5, 0.5, 2)
        r_b = cv2.Rodrigues(np.array([a, b, rng.uniform(-0.3, 0.3)]))[0]
        centre = np.array([0.14, 0.10, 0.0])
        t_b = np.array([ray[0], ray[1], 1.0]) * rng.uniform(0.7, 0.9) - r_b @ centre
        img = renderer.blank(120.0)
        renderer.draw(img, board_patch(tex, 0.04 / 160, margin, r_b, t_b))
        p = tmp / f"c_{i:02d}.png"
        cv2.imwrite(str(p), renderer.finish(img, rng))
        out.append(p)
    return out


def test_views_never_near_the_corners_are_refused(tmp_path: Path, capsys: Any) -> None:
    views = _central_views(12, tmp_path / "central")
    out = tmp_path / "cam.yaml"
    rc = cli.main(["--images", str(tmp_path / "central"), *BOARD_ARGS, "--out", str(out)])
    cap = capsys.readouterr()
    line = _one_line_error(cap.err)
    assert rc == 2 and not out.exists()
    assert "never seen near the top-left, top-right, bottom-right, bottom-left corners" in line
    assert "top-left 0" in line
    assert len(views) == 12 and "usable views: 12" in cap.out  # the views themselves were fine


def test_an_rms_over_the_threshold_is_refused(e2e: dict[str, Any], tmp_path: Path, capsys: Any) -> None:
    out = tmp_path / "cam.yaml"
    rc = cli.main(
        [
            "--images",
            str(e2e["work"] / "calib" / "*.png"),
            *BOARD_ARGS,
            "--out",
            str(out),
            "--max-rms",
            "0.01",
        ]
    )
    line = _one_line_error(capsys.readouterr().err)
    assert rc == 2 and not out.exists()
    assert "RMS reprojection error" in line and "exceeds max_rms_px = 0.01 px" in line


def test_unreadable_and_odd_sized_images_are_reported_not_fatal(
    e2e: dict[str, Any], tmp_path: Path, capsys: Any
) -> None:
    d = _copy(sorted((e2e["work"] / "calib").glob("*.png")), tmp_path / "mixed")
    (d / "zz_broken.png").write_bytes(b"\x89PNG not really")
    cv2.imwrite(str(d / "zz_small.png"), np.zeros((480, 640), np.uint8))
    cv2.imwrite(str(d / "zz_blank.png"), np.full((HEIGHT, WIDTH), 128, np.uint8))
    out = tmp_path / "cam.yaml"
    rc = cli.main(["--images", str(d / "*.png"), *BOARD_ARGS, "--out", str(out)])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    assert "zz_broken.png" in cap.out and "cannot decode" in cap.out
    assert "image is 640x480 px, the first one 1920x1080 px" in cap.out
    assert "zz_blank.png" in cap.out and "no board found" in cap.out
    assert load_camera(out).width_px == WIDTH


def test_rational_polynomial_model_writes_eight_coefficients(
    e2e: dict[str, Any], tmp_path: Path, capsys: Any
) -> None:
    out = tmp_path / "cam.yaml"
    rc = cli.main(
        [
            "--images",
            str(e2e["work"] / "calib"),
            *BOARD_ARGS,
            "--out",
            str(out),
            "--model",
            "rational_polynomial",
        ]
    )
    assert rc == 0, capsys.readouterr().err
    cam = load_camera(out)
    assert cam.distortion_model == "rational_polynomial" and len(cam.distortion) == 8
    assert abs(cam.K[0, 0] / TRUE_K[0, 0] - 1) < 0.005 and abs(cam.K[1, 2] / TRUE_K[1, 2] - 1) < 0.005


def test_board_image_has_its_true_size_and_is_detectable(tmp_path: Path, capsys: Any) -> None:
    path = tmp_path / "board.png"
    rc = cli.main([*BOARD_ARGS, "--board-image", str(path), "--dpi", "300"])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    data = path.read_bytes()
    i = data.index(b"pHYs")
    ppm_x, ppm_y, unit = struct.unpack(">IIB", data[i + 4 : i + 13])
    assert unit == 1 and ppm_x == ppm_y == round(300 / 0.0254)
    assert struct.unpack(">I", data[i + 13 : i + 17])[0] == zlib.crc32(data[i : i + 13]) & 0xFFFFFFFF
    sq_px = round(0.04 / 0.0254 * 300)  # 472 px: 39.96 mm printed
    assert f"square {1000 * sq_px / (300 / 0.0254):.2f} mm" in cap.out
    assert "board 279.7 x 199.8 mm" in cap.out
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    view = ViewDetector(BOARD).detect(img, "board.png")
    assert view.usable and len(view.ids) == BOARD.corner_count
    # the corners are one square apart in the printed image
    corners = np.zeros((BOARD.corner_count, 2))
    corners[view.ids] = view.corners_px
    grid = corners.reshape(4, 6, 2)
    assert np.allclose(np.diff(grid[:, :, 0], axis=1), sq_px, atol=0.3)
    assert np.allclose(np.diff(grid[:, :, 1], axis=0), sq_px, atol=0.3)


def test_board_spec_errors() -> None:
    with pytest.raises(ConfigError, match="smaller than the square"):
        BoardSpec(7, 5, 0.04, 0.05)
    assert BoardSpec(7, 5, 0.04, 0.03, "DICT_4X4_50").corner_count == 24  # 17 markers of 50: fine
    with pytest.raises(ConfigError, match="needs 60 markers but DICT_4X4_50 has 50"):
        BoardSpec(12, 10, 0.02, 0.015, "DICT_4X4_50")
    with pytest.raises(ConfigError, match="unknown ArUco dictionary"):
        BoardSpec(7, 5, 0.04, 0.03, "DICT_9X9_7")


class _FakeDevice:
    """Delivers rendered views, each several times (a camera holding one pose), then fails."""

    def __init__(self, paths: list[Path], repeat: int) -> None:
        self.frames = [cv2.imread(str(p)) for p in paths for _ in range(repeat)]
        self.read_count = 0
        self.released = False

    def isOpened(self) -> bool:  # OpenCV's spelling
        return True

    def read(self) -> tuple[bool, Any]:
        if self.read_count >= len(self.frames):
            return False, None
        self.read_count += 1
        return True, self.frames[self.read_count - 1]

    def release(self) -> None:
        self.released = True


def test_live_capture_saves_new_views_until_the_coverage_is_enough(
    e2e: dict[str, Any], tmp_path: Path, capsys: Any
) -> None:
    views = sorted((e2e["work"] / "calib").glob("*.png"))
    dev = _FakeDevice(views, repeat=3)
    save = tmp_path / "saved"
    out = tmp_path / "cam.yaml"
    args = cli._parser().parse_args(
        ["--device", "0", "--every", "2", "--save-dir", str(save), *BOARD_ARGS, "--out", str(out), "--quiet"]
    )
    rc = cli.run(args, opener=lambda target, w, h: dev)
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    assert "coverage is enough" in cap.out and dev.released
    assert dev.read_count < len(dev.frames)  # it stopped by itself
    saved = sorted(save.glob("view_*.png"))
    # every second frame is looked at, but a pose already saved is not saved again
    assert 10 <= len(saved) <= dev.read_count // 3 + 1
    views_saved = [ViewDetector(BOARD).detect(cv2.imread(str(p), 0), p.name) for p in saved]
    cov = measure_coverage(views_saved, WIDTH, HEIGHT)
    assert not cov.missing_zones(IntrinsicsSettings().min_corner_zone_points) and cov.fraction >= 0.7
    cam = load_camera(out)
    assert abs(cam.K[0, 0] / TRUE_K[0, 0] - 1) < 0.005


def test_coverage_counts_corners_per_zone() -> None:
    s = IntrinsicsSettings(coverage_cols=4, coverage_rows=2, corner_zone=0.25)
    pts = np.array([[10.0, 10.0], [390.0, 10.0], [390.0, 190.0], [200.0, 100.0]])
    view = CharucoView("a", np.arange(4, dtype=np.int32), pts)
    bad = CharucoView("b", np.arange(1, dtype=np.int32), np.array([[10.0, 190.0]]), reason="1 corners")
    cov = measure_coverage([view, bad], 400, 200, s)
    assert dict(cov.zone_points) == {"top-left": 1, "top-right": 1, "bottom-right": 1, "bottom-left": 0}
    assert cov.missing_zones(1) == ["bottom-left"]  # the unusable view does not count
    assert cov.counts.tolist() == [[1, 0, 0, 1], [0, 0, 1, 1]]
    assert cov.fraction == 0.5 and cov.ascii_map() == ["+..+", "..++"]


def test_refusal_reasons_without_calibrating() -> None:
    views = [CharucoView.unusable(f"{i}.png", "no board found") for i in range(3)]
    o = run_intrinsic_calibration(views, 640, 480, BOARD)
    assert o.result is None and not o.accepted
    assert o.refusals[0] == "only 0 usable views of 3 images (needs >= 10); unusable: 3 no board found"


def test_camera_info_fields_give_the_camera_model() -> None:
    k = [958.4, 0.0, 967.3, 0.0, 956.9, 531.6, 0.0, 0.0, 1.0]
    cam = camera_from_camera_info(1920, 1080, "plumb_bob", list(TRUE_D), k, name="overhead_cam")
    assert cam.name == "overhead_cam" and (cam.width_px, cam.height_px) == (1920, 1080)
    assert cam.matrix == tuple(k) and cam.distortion == tuple(TRUE_D)
    none = camera_from_camera_info(640, 480, "", [], [500.0, 0, 320, 0, 500, 240, 0, 0, 1])
    assert none.distortion_model == "plumb_bob" and none.distortion == (0.0,) * 5
    with pytest.raises(ConfigError, match=r"K is all zero, i\.e\. the camera driver has no calibration"):
        camera_from_camera_info(640, 480, "plumb_bob", [], [0.0] * 9, where="camera_info on /cam/camera_info")
    with pytest.raises(ConfigError, match="equidistant"):
        camera_from_camera_info(640, 480, "equidistant", [0.1, 0, 0, 0], k)
    with pytest.raises(ConfigError, match="binning 2x2 is not supported"):
        camera_from_camera_info(640, 480, "plumb_bob", [], k, binning=(2, 2))
    with pytest.raises(ConfigError, match="region of interest"):
        camera_from_camera_info(640, 480, "plumb_bob", [], k, roi=(10, 10, 100, 100))


def test_a_board_of_the_other_opencv_layout_is_recognised(tmp_path: Path, capsys: Any) -> None:
    legacy = BoardSpec(6, 4, 0.04, 0.03, "DICT_5X5_100", legacy_pattern=True)
    files = []
    for i, margin in enumerate((60, 90, 120)):
        img = legacy.board().generateImage((1440, 1040), marginSize=margin)
        files.append(tmp_path / f"v{i}.png")
        cv2.imwrite(str(files[-1]), img)
    asked = BoardSpec(6, 4, 0.04, 0.03, "DICT_5X5_100")  # the current layout: markers, but no corners
    views, _ = cli.detect_files(files, ViewDetector(asked))
    assert all(v.reason is not None and v.reason.endswith("markers but no corners") for v in views)
    spec, views = cli._try_other_layout(asked, views, files, IntrinsicsSettings())
    assert spec.legacy_pattern and all(v.usable and len(v.ids) == 15 for v in views)
    assert "give --legacy-pattern next time" in capsys.readouterr().out
