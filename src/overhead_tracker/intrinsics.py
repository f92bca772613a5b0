"""Intrinsic camera calibration from views of a ChArUco board (pure: no ROS).

A ChArUco board is a chessboard whose white squares hold ArUco markers: every chessboard corner is
identified by the markers around it, so a view needs only part of the board, and views with the board
at the image corners (where distortion is largest) are easy to take. The corners are found with
``cv2.aruco.CharucoDetector`` (OpenCV >= 4.7) and the camera solved with ``cv2.calibrateCameraExtended``
on the corners' known board positions (``plumb_bob``: k1, k2, p1, p2, k3; ``rational_polynomial``:
k1, k2, p1, p2, k3, k4, k5, k6). The result is written as the ROS camera-calibration YAML that the
tracker reads (:func:`overhead_tracker.camera.save_camera`).

What is accepted (:class:`~overhead_tracker.settings.IntrinsicsSettings`): at least ``min_views`` usable
views (``min_corners_per_view`` corners, not on one line), detected corners in each of the four corner
zones of the image, and an RMS reprojection error of at most ``max_rms_px``; otherwise the calibration
is refused with the reason (:attr:`CalibrationOutcome.refusals`). Views far worse than the others
(motion blur, a bent board) are dropped once and the camera solved again.

Board conventions: ``squares_x`` squares along the board's x axis (the printed image's width),
``squares_y`` along y (its height); board coordinates have their origin at the top-left corner of the
printed board, x to the right, y down (OpenCV's). The top-left square is black unless the board uses
OpenCV's legacy layout (``legacy_pattern``, boards made before OpenCV 4.6 with an even number of rows).

Entry points
------------
:class:`BoardSpec`
    The board: squares, sizes (m), dictionary; :meth:`BoardSpec.board` gives the OpenCV board.
:class:`ViewDetector`, :class:`CharucoView`
    ChArUco corners of one image, and whether the view is usable.
:func:`measure_coverage`, :class:`Coverage`
    Where the corners of the usable views fall in the image.
:func:`calibrate_views`, :class:`IntrinsicsResult`
    The camera solved from views (no acceptance checks).
:func:`run_intrinsic_calibration`, :class:`CalibrationOutcome`
    Detection results in, checks, outlier views, solve and the refusals out.
:func:`format_report`, :func:`outcome_header`
    The plain-text report and the comment header of the YAML file.
:func:`board_image`, :func:`png_bytes_with_dpi`
    The printable board, with its true size printed on it.
"""

from __future__ import annotations

import math
import struct
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from .camera import DISTORTION_MODELS, CameraModel
from .config import dictionary_size
from .exceptions import ConfigError, IntrinsicsError
from .settings import IntrinsicsSettings

#: The four corner zones of an image, in the order reported.
CORNER_ZONES = ("top-left", "top-right", "bottom-right", "bottom-left")

#: Distortion coefficients solved for each model (the ROS file's count).
MODEL_COEFFICIENTS = {"plumb_bob": 5, "rational_polynomial": 8}

#: Names of the distortion coefficients, in OpenCV's order.
COEFFICIENT_NAMES = ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6")

_M_PER_INCH = 0.0254


@dataclass(frozen=True)
class BoardSpec:
    """A ChArUco board.

    Attributes
    ----------
    squares_x, squares_y : int
        Squares along the board's x axis (printed width) and y axis (printed height), >= 3 each.
    square_size_m : float
        Side of a chessboard square as printed (measure it), m.
    marker_size_m : float
        Side of an ArUco marker inside a white square, m (less than ``square_size_m``).
    dictionary : str
        Predefined ArUco dictionary, e.g. ``DICT_5X5_100``.
    legacy_pattern : bool
        OpenCV's layout before 4.6 (differs for an even number of rows).

    Raises
    ------
    ConfigError
        Sizes that are not positive, markers not smaller than squares, an unknown dictionary or one with
        fewer markers than the board needs.
    """

    squares_x: int
    squares_y: int
    square_size_m: float
    marker_size_m: float
    dictionary: str = "DICT_5X5_100"
    legacy_pattern: bool = False

    def __post_init__(self) -> None:
        if self.squares_x < 3 or self.squares_y < 3:
            raise ConfigError(
                f"a ChArUco board needs >= 3 squares each way, got {self.squares_x} x {self.squares_y}"
            )
        if not (math.isfinite(self.square_size_m) and self.square_size_m > 0):
            raise ConfigError(f"square size must be > 0 m, got {self.square_size_m!r}")
        if not (math.isfinite(self.marker_size_m) and 0 < self.marker_size_m < self.square_size_m):
            raise ConfigError(
                f"marker size must be > 0 and smaller than the square ({self.square_size_m:g} m), "
                f"got {self.marker_size_m!r}"
            )
        n = dictionary_size(self.dictionary, "dictionary")
        need = self.squares_x * self.squares_y // 2
        if need > n:
            raise ConfigError(
                f"a {self.squares_x} x {self.squares_y} ChArUco board needs {need} markers but "
                f"{self.dictionary} has {n}; use a larger dictionary"
            )

    def board(self) -> Any:
        """The ``cv2.aruco.CharucoBoard``."""
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary.upper()))
        b = cv2.aruco.CharucoBoard(
            (self.squares_x, self.squares_y), float(self.square_size_m), float(self.marker_size_m), d
        )
        if self.legacy_pattern:
            b.setLegacyPattern(True)
        return b

    @property
    def corner_count(self) -> int:
        """Number of inner chessboard corners (the points calibrated from)."""
        return (self.squares_x - 1) * (self.squares_y - 1)

    def corners_m(self) -> NDArray[np.float64]:
        """Board coordinates of the inner corners by ChArUco id, shape (N, 3), m (z = 0)."""
        return np.asarray(self.board().getChessboardCorners(), dtype=np.float64).reshape(-1, 3)

    def describe(self) -> str:
        """One line naming the board."""
        legacy = ", legacy pattern" if self.legacy_pattern else ""
        return (
            f"ChArUco {self.squares_x} x {self.squares_y} squares of {1000 * self.square_size_m:.1f} mm, "
            f"markers {1000 * self.marker_size_m:.1f} mm, {self.dictionary}{legacy}"
        )


@dataclass(frozen=True, eq=False)
class CharucoView:
    """The ChArUco corners found in one image.

    Attributes
    ----------
    name : str
        File name or frame number.
    ids : ndarray, shape (n,), int
        ChArUco corner ids (indices into :meth:`BoardSpec.corners_m`).
    corners_px : ndarray, shape (n, 2), px
        Their sub-pixel positions in the (distorted) image.
    markers : int
        ArUco markers of the board detected.
    reason : str or None
        Why the view is not usable (None: usable).
    """

    name: str
    ids: NDArray[np.int32]
    corners_px: NDArray[np.float64]
    markers: int = 0
    reason: str | None = None

    @property
    def usable(self) -> bool:
        return self.reason is None

    @staticmethod
    def unusable(name: str, reason: str) -> CharucoView:
        """A view without corners (unreadable image, wrong size...)."""
        return CharucoView(name, np.zeros(0, np.int32), np.zeros((0, 2)), 0, reason)


class ViewDetector:
    """Finds the ChArUco corners of one board in images of one size.

    Parameters
    ----------
    spec : BoardSpec
    settings : IntrinsicsSettings
        ``min_corners_per_view``.
    """

    def __init__(self, spec: BoardSpec, settings: IntrinsicsSettings | None = None) -> None:
        self.spec = spec
        self.settings = settings or IntrinsicsSettings()
        self.board = spec.board()
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        self._detector = cv2.aruco.CharucoDetector(
            self.board, cv2.aruco.CharucoParameters(), params, cv2.aruco.RefineParameters()
        )

    def detect(self, gray: NDArray[np.uint8], name: str) -> CharucoView:
        """The corners of the board in a grey image, and whether the view is usable."""
        cc, ci, _mc, mi = self._detector.detectBoard(gray)
        markers = 0 if mi is None else len(np.ravel(mi))
        if ci is None or cc is None or len(np.ravel(ci)) == 0:
            why = "no board found" if markers == 0 else f"{markers} markers but no corners"
            return CharucoView(name, np.zeros(0, np.int32), np.zeros((0, 2)), markers, why)
        ids = np.asarray(ci, dtype=np.int32).ravel()
        corners = np.asarray(cc, dtype=np.float64).reshape(-1, 2)
        need = self.settings.min_corners_per_view
        reason = None
        if len(ids) < need:
            reason = f"{len(ids)} corners (needs >= {need})"
        elif self.board.checkCharucoCornersCollinear(ids.reshape(-1, 1)):
            reason = "corners on one line"
        return CharucoView(name, ids, corners, markers, reason)


@dataclass(frozen=True, eq=False)
class Coverage:
    """Where the detected corners of the usable views fall in the image.

    Attributes
    ----------
    width_px, height_px : int
    counts : ndarray, shape (rows, cols), int
        Corners in each cell of the coverage grid.
    corner_zone : float
        Size of a corner zone as a fraction of the width and height.
    zone_points : tuple of (zone name, corners)
        Corners in each of :data:`CORNER_ZONES`.
    span_x, span_y : float
        Fraction of the width and of the height spanned by the corners.
    """

    width_px: int
    height_px: int
    counts: NDArray[np.int64]
    corner_zone: float
    zone_points: tuple[tuple[str, int], ...]
    span_x: float
    span_y: float

    @property
    def fraction(self) -> float:
        """Fraction of the grid's cells holding at least one corner."""
        return float(np.count_nonzero(self.counts)) / self.counts.size

    def missing_zones(self, min_points: int) -> list[str]:
        """Corner zones with fewer than ``min_points`` corners."""
        return [z for z, n in self.zone_points if n < min_points]

    def ascii_map(self) -> list[str]:
        """The grid, one string per row: ``#`` >= 3 corners, ``+`` 1-2, ``.`` none."""
        return ["".join("#" if n >= 3 else "+" if n > 0 else "." for n in row) for row in self.counts]


def measure_coverage(
    views: Sequence[CharucoView], width_px: int, height_px: int, settings: IntrinsicsSettings | None = None
) -> Coverage:
    """Coverage of the image by the corners of the usable ``views``."""
    s = settings or IntrinsicsSettings()
    pts = [v.corners_px for v in views if v.usable and len(v.corners_px)]
    p = np.vstack(pts) if pts else np.zeros((0, 2))
    cols, rows = s.coverage_cols, s.coverage_rows
    counts = np.zeros((rows, cols), dtype=np.int64)
    if len(p):
        cx = np.clip((p[:, 0] + 0.5) / width_px * cols, 0, cols - 1).astype(int)
        cy = np.clip((p[:, 1] + 0.5) / height_px * rows, 0, rows - 1).astype(int)
        np.add.at(counts, (cy, cx), 1)
    zx, zy = s.corner_zone * width_px, s.corner_zone * height_px
    u, v = (p[:, 0] + 0.5, p[:, 1] + 0.5) if len(p) else (np.zeros(0), np.zeros(0))
    left, right = u < zx, u > width_px - zx
    top, bottom = v < zy, v > height_px - zy
    zones = (
        ("top-left", int(np.count_nonzero(top & left))),
        ("top-right", int(np.count_nonzero(top & right))),
        ("bottom-right", int(np.count_nonzero(bottom & right))),
        ("bottom-left", int(np.count_nonzero(bottom & left))),
    )
    span_x = float((u.max() - u.min()) / width_px) if len(p) else 0.0
    span_y = float((v.max() - v.min()) / height_px) if len(p) else 0.0
    return Coverage(width_px, height_px, counts, s.corner_zone, zones, span_x, span_y)


@dataclass(frozen=True)
class ViewError:
    """Fit of one view under the solved camera.

    Attributes
    ----------
    name : str
    corners : int
    rms_px, max_px : float
        RMS and largest distance between detected and reprojected corners, px.
    tilt_deg : float
        Angle between the board's normal and the optical axis, deg.
    distance_m : float
        Distance of the board's origin from the camera, m.
    """

    name: str
    corners: int
    rms_px: float
    max_px: float
    tilt_deg: float
    distance_m: float


@dataclass(frozen=True)
class IntrinsicsResult:
    """A solved camera.

    Attributes
    ----------
    camera : CameraModel
    rms_px : float
        RMS reprojection error over every corner of the views used, px.
    views : tuple of ViewError
        The views used.
    dropped : tuple of ViewError
        Views dropped as outliers (their errors under the first solve).
    std : dict of str to float
        Standard deviations of ``fx, fy, cx, cy`` (px) and the distortion coefficients, from
        ``calibrateCameraExtended``.
    new_camera_matrix : tuple of 9 floats
        ``cv2.getOptimalNewCameraMatrix(K, D, size, alpha=0)``: the file's projection matrix.
    """

    camera: CameraModel
    rms_px: float
    views: tuple[ViewError, ...]
    dropped: tuple[ViewError, ...] = ()
    std: dict[str, float] = field(default_factory=dict)
    new_camera_matrix: tuple[float, ...] = ()

    @property
    def corners(self) -> int:
        return sum(v.corners for v in self.views)


def _flags(model: str, fix_k3: bool, zero_tangent: bool) -> int:
    if model not in MODEL_COEFFICIENTS:
        raise ConfigError(
            f"distortion model {model!r} is not supported; use one of {sorted(MODEL_COEFFICIENTS)}"
        )
    flags = 0
    if model == "rational_polynomial":
        flags |= cv2.CALIB_RATIONAL_MODEL
    if fix_k3:
        flags |= cv2.CALIB_FIX_K3
    if zero_tangent:
        flags |= cv2.CALIB_ZERO_TANGENT_DIST
    return flags


def _solve(
    views: Sequence[CharucoView],
    corners_m: NDArray[np.float64],
    size: tuple[int, int],
    flags: int,
    n_coeffs: int,
) -> tuple[float, NDArray[np.float64], NDArray[np.float64], list[Any], list[Any], NDArray[np.float64]]:
    obj = [corners_m[v.ids].astype(np.float32).reshape(-1, 1, 3) for v in views]
    img = [v.corners_px.astype(np.float32).reshape(-1, 1, 2) for v in views]
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-12)
    try:
        rms, k, d, rvecs, tvecs, std_int, _std_ext, _per = cv2.calibrateCameraExtended(
            obj, img, size, np.eye(3), np.zeros(max(n_coeffs, 5)), flags=flags, criteria=crit
        )
    except cv2.error as ex:
        first = str(ex).strip().splitlines()[-1] if str(ex).strip() else "cv2.error"
        raise IntrinsicsError(f"cv2.calibrateCamera failed on {len(views)} views: {first}") from None
    km: NDArray[np.float64] = np.asarray(k, dtype=np.float64)
    dv: NDArray[np.float64] = np.zeros(n_coeffs)
    got = np.asarray(d, dtype=np.float64).ravel()[:n_coeffs]
    dv[: len(got)] = got
    if not (np.all(np.isfinite(km)) and np.all(np.isfinite(dv)) and km[0, 0] > 0 and km[1, 1] > 0):
        raise IntrinsicsError(f"the calibration diverged (camera matrix {km.ravel().tolist()})")
    std: NDArray[np.float64] = np.asarray(std_int, dtype=np.float64).ravel()
    return float(rms), km, dv, list(rvecs), list(tvecs), std


def _view_errors(
    views: Sequence[CharucoView],
    corners_m: NDArray[np.float64],
    k: NDArray[np.float64],
    d: NDArray[np.float64],
    rvecs: Sequence[Any],
    tvecs: Sequence[Any],
) -> list[ViewError]:
    out = []
    for v, rv, tv in zip(views, rvecs, tvecs, strict=True):
        proj, _ = cv2.projectPoints(corners_m[v.ids], rv, tv, k, d)
        e = np.linalg.norm(proj.reshape(-1, 2) - v.corners_px, axis=1)
        r, _ = cv2.Rodrigues(rv)
        tilt = math.degrees(math.acos(min(1.0, abs(float(r[2, 2])))))
        out.append(
            ViewError(
                v.name,
                len(v.ids),
                float(np.sqrt(np.mean(e**2))),
                float(e.max()),
                tilt,
                float(np.linalg.norm(tv)),
            )
        )
    return out


def calibrate_views(
    views: Sequence[CharucoView],
    width_px: int,
    height_px: int,
    spec: BoardSpec,
    model: str = "plumb_bob",
    *,
    settings: IntrinsicsSettings | None = None,
    fix_k3: bool = False,
    zero_tangent: bool = False,
    camera_name: str = "camera",
    drop_outliers: bool = True,
) -> IntrinsicsResult:
    """Solve the camera from the usable ``views`` (no acceptance checks but a sane solve).

    Parameters
    ----------
    views : sequence of CharucoView
        Unusable views are skipped.
    width_px, height_px : int
        Image size of every view, px.
    spec : BoardSpec
    model : str
        ``plumb_bob`` or ``rational_polynomial``.
    settings : IntrinsicsSettings
        ``outlier_view_factor``, ``max_rms_px`` and ``min_views`` (outlier dropping).
    fix_k3, zero_tangent : bool
        Keep k3 at 0; keep p1 = p2 = 0.
    camera_name : str
        ``camera_name`` of the result.
    drop_outliers : bool
        Drop views far worse than the median once and solve again.

    Raises
    ------
    IntrinsicsError
        Fewer than 3 usable views, or OpenCV fails or diverges.
    """
    s = settings or IntrinsicsSettings()
    used = [v for v in views if v.usable]
    if len(used) < 3:
        raise IntrinsicsError(f"calibration needs >= 3 usable views, got {len(used)}")
    flags = _flags(model, fix_k3, zero_tangent)
    n_coeffs = MODEL_COEFFICIENTS[model]
    corners_m = spec.corners_m()
    size = (int(width_px), int(height_px))
    rms, k, d, rvecs, tvecs, std = _solve(used, corners_m, size, flags, n_coeffs)
    errs = _view_errors(used, corners_m, k, d, rvecs, tvecs)
    dropped: list[ViewError] = []
    if drop_outliers:
        med = float(np.median([e.rms_px for e in errs]))
        limit = max(s.outlier_view_factor * med, s.max_rms_px)
        bad = [i for i, e in enumerate(errs) if e.rms_px > limit]
        if bad and len(used) - len(bad) >= max(3, s.min_views):
            dropped = [errs[i] for i in bad]
            used = [v for i, v in enumerate(used) if i not in bad]
            rms, k, d, rvecs, tvecs, std = _solve(used, corners_m, size, flags, n_coeffs)
            errs = _view_errors(used, corners_m, k, d, rvecs, tvecs)
    camera = CameraModel(
        name=camera_name,
        width_px=size[0],
        height_px=size[1],
        matrix=tuple(float(x) for x in k.ravel()),
        distortion_model=model,
        distortion=tuple(float(x) for x in d),
    )
    assert len(camera.distortion) in DISTORTION_MODELS[model]
    names = ("fx", "fy", "cx", "cy", *COEFFICIENT_NAMES[:n_coeffs])
    std_map = {n: float(std[i]) for i, n in enumerate(names) if i < len(std)}
    new_k, _roi = cv2.getOptimalNewCameraMatrix(k, d, size, 0.0)
    return IntrinsicsResult(
        camera,
        rms,
        tuple(errs),
        tuple(dropped),
        std_map,
        tuple(float(x) for x in np.asarray(new_k, dtype=np.float64).ravel()),
    )


@dataclass(frozen=True, eq=False)
class CalibrationOutcome:
    """Everything one calibration run found.

    Attributes
    ----------
    spec : BoardSpec
    model : str
    views : tuple of CharucoView
        Every image looked at, usable or not.
    coverage : Coverage
    result : IntrinsicsResult or None
        None when there were too few usable views to solve.
    refusals : tuple of str
        Why the calibration is refused (empty: accepted).
    """

    spec: BoardSpec
    model: str
    views: tuple[CharucoView, ...]
    coverage: Coverage
    result: IntrinsicsResult | None
    refusals: tuple[str, ...]

    @property
    def accepted(self) -> bool:
        return self.result is not None and not self.refusals

    @property
    def usable_views(self) -> int:
        return sum(v.usable for v in self.views)


def run_intrinsic_calibration(
    views: Sequence[CharucoView],
    width_px: int,
    height_px: int,
    spec: BoardSpec,
    model: str = "plumb_bob",
    *,
    settings: IntrinsicsSettings | None = None,
    fix_k3: bool = False,
    zero_tangent: bool = False,
    camera_name: str = "camera",
) -> CalibrationOutcome:
    """Check the views, solve the camera and decide whether to accept it.

    Refusals (each a sentence in :attr:`CalibrationOutcome.refusals`): fewer than ``min_views`` usable
    views (then nothing is solved), a corner zone of the image with fewer than
    ``min_corner_zone_points`` corners, an RMS reprojection error above ``max_rms_px``.

    Raises
    ------
    IntrinsicsError
        If OpenCV fails or diverges.
    """
    s = settings or IntrinsicsSettings()
    _flags(model, fix_k3, zero_tangent)
    coverage = measure_coverage(views, width_px, height_px, s)
    usable = [v for v in views if v.usable]
    refusals: list[str] = []
    if len(usable) < s.min_views:
        why: dict[str, int] = {}
        for v in views:
            if v.reason is not None:
                key = "corners on one line" if v.reason == "corners on one line" else v.reason.split(":")[0]
                key = "too few corners" if "corners (needs" in key else key
                why[key] = why.get(key, 0) + 1
        detail = ", ".join(f"{n} {k}" for k, n in sorted(why.items(), key=lambda kv: -kv[1]))
        refusals.append(
            f"only {len(usable)} usable views of {len(views)} images (needs >= {s.min_views})"
            + (f"; unusable: {detail}" if detail else "")
        )
    missing = coverage.missing_zones(s.min_corner_zone_points)
    if missing:
        zone = f"{100 * s.corner_zone:.0f} %"
        refusals.append(
            f"the board was never seen near the {', '.join(missing)} corner{'s' if len(missing) > 1 else ''} "
            f"of the image (each corner zone, {zone} of the width and height, needs >= "
            f"{s.min_corner_zone_points} corners; got "
            + ", ".join(f"{z} {n}" for z, n in coverage.zone_points)
            + "): add views with the board there"
        )
    result = None
    if len(usable) >= s.min_views:
        result = calibrate_views(
            usable,
            width_px,
            height_px,
            spec,
            model,
            settings=s,
            fix_k3=fix_k3,
            zero_tangent=zero_tangent,
            camera_name=camera_name,
        )
        if result.rms_px > s.max_rms_px:
            worst = sorted(result.views, key=lambda e: -e.rms_px)[:3]
            refusals.append(
                f"RMS reprojection error {result.rms_px:.3f} px exceeds max_rms_px = {s.max_rms_px:g} px "
                "(worst views: " + ", ".join(f"{e.name} {e.rms_px:.2f} px" for e in worst) + ")"
            )
    return CalibrationOutcome(spec, model, tuple(views), coverage, result, tuple(refusals))


def _fmt_std(std: dict[str, float], key: str) -> str:
    return f" ± {std[key]:.3g}" if key in std and math.isfinite(std[key]) else ""


def format_report(outcome: CalibrationOutcome, per_view: bool = True) -> str:
    """The plain-text report of a calibration run: views, coverage, intrinsics, per-view errors."""
    o = outcome
    c = o.coverage
    lines = [
        f"board: {o.spec.describe()}",
        f"images: {len(o.views)}, usable views: {o.usable_views}, image size {c.width_px}x{c.height_px} px",
    ]
    if per_view:
        for v in o.views:
            state = "usable" if v.usable else f"not used: {v.reason}"
            lines.append(f"  {v.name:32s} {len(v.ids):4d} corners  {state}")
    zone = f"{100 * c.corner_zone:.0f} %"
    lines.append(
        f"coverage: {100 * c.fraction:.0f} % of a {c.counts.shape[1]}x{c.counts.shape[0]} grid, "
        f"spanning {100 * c.span_x:.0f} % of the width and {100 * c.span_y:.0f} % of the height; "
        f"corners in the corner zones ({zone}): " + ", ".join(f"{z} {n}" for z, n in c.zone_points)
    )
    lines += [f"  |{row}|" for row in c.ascii_map()]
    r = o.result
    if r is not None:
        cam = r.camera
        k = cam.matrix
        lines.append(
            f"calibration ({o.model}, {len(r.views)} views, {r.corners} corners): "
            f"RMS reprojection error {r.rms_px:.4f} px"
        )
        lines.append(
            f"  fx {k[0]:.3f}{_fmt_std(r.std, 'fx')}  fy {k[4]:.3f}{_fmt_std(r.std, 'fy')}  "
            f"cx {k[2]:.3f}{_fmt_std(r.std, 'cx')}  cy {k[5]:.3f}{_fmt_std(r.std, 'cy')}  (px)"
        )
        lines.append(
            "  distortion: "
            + "  ".join(
                f"{n} {x:.6g}{_fmt_std(r.std, n)}"
                for n, x in zip(COEFFICIENT_NAMES, cam.distortion, strict=False)
            )
        )
        tilts = [e.tilt_deg for e in r.views]
        lines.append(f"  board tilt over the views: {min(tilts):.0f} to {max(tilts):.0f} deg")
        if per_view:
            lines.append("  per-view reprojection error (px), RMS / max, board tilt (deg), distance (m):")
            for e in r.views:
                lines.append(
                    f"    {e.name:32s} {e.rms_px:7.3f} / {e.max_px:7.3f}  tilt {e.tilt_deg:5.1f}  "
                    f"{e.distance_m:6.3f} m"
                )
        for e in r.dropped:
            lines.append(f"  dropped as an outlier: {e.name} (RMS {e.rms_px:.2f} px, max {e.max_px:.2f} px)")
    if o.refusals:
        lines.append("REFUSED:")
        lines += [f"  - {x}" for x in o.refusals]
    else:
        lines.append("accepted")
    return "\n".join(lines)


def outcome_header(outcome: CalibrationOutcome, tool: str, when: str) -> str:
    """Comment lines for the calibration YAML: tool, time, board, views, RMS, coverage."""
    r = outcome.result
    assert r is not None
    c = outcome.coverage
    return "\n".join(
        [
            f"Intrinsic calibration written by {tool} on {when}.",
            f"Board: {outcome.spec.describe()}.",
            f"{len(r.views)} views, {r.corners} corners; RMS reprojection error {r.rms_px:.4f} px"
            + (f"; {len(r.dropped)} outlier views dropped" if r.dropped else "")
            + ".",
            f"Coverage: {100 * c.fraction:.0f} % of a {c.counts.shape[1]}x{c.counts.shape[0]} grid; "
            "corner zones: " + ", ".join(f"{z} {n}" for z, n in c.zone_points) + ".",
            "Format: ROS camera_calibration / camera_info_manager "
            "(read by overhead-tracker, overhead-calibrate).",
        ]
    )


def board_image(spec: BoardSpec, dpi: float, margin_mm: float = 15.0) -> tuple[NDArray[np.uint8], str]:
    """The printable board at ``dpi`` with a white margin and its true size printed under it.

    Every square is a whole number of pixels, so the printed square is ``round(square * dpi / 25.4 mm)``
    pixels; the size printed on the sheet (and returned) is that true size.

    Returns
    -------
    image : ndarray, shape (H, W), uint8
    caption : str
        The text printed on the sheet.

    Raises
    ------
    ConfigError
        If the squares would be smaller than 20 px at this resolution, or ``dpi`` is not positive.
    """
    if not (math.isfinite(dpi) and dpi > 0):
        raise ConfigError(f"--dpi must be > 0, got {dpi!r}")
    px_per_m = dpi / _M_PER_INCH
    sq_px = round(spec.square_size_m * px_per_m)
    if sq_px < 20:
        raise ConfigError(
            f"at {dpi:g} dpi a {1000 * spec.square_size_m:.1f} mm square is only {sq_px} px; use a higher dpi"
        )
    bw, bh = spec.squares_x * sq_px, spec.squares_y * sq_px
    board = spec.board().generateImage((bw, bh), marginSize=0, borderBits=1)
    true_sq_mm = 1000.0 * sq_px / px_per_m
    true_mk_mm = 1000.0 * spec.marker_size_m * sq_px / (spec.square_size_m * px_per_m)
    w_mm, h_mm = spec.squares_x * true_sq_mm, spec.squares_y * true_sq_mm
    margin = max(round(margin_mm / 1000.0 * px_per_m), 4)
    legacy = " (legacy pattern)" if spec.legacy_pattern else ""
    caption_lines = [
        f"ChArUco board {spec.squares_x} x {spec.squares_y} squares, {spec.dictionary}{legacy}",
        f"square {true_sq_mm:.2f} mm, marker {true_mk_mm:.2f} mm, board {w_mm:.1f} x {h_mm:.1f} mm "
        f"at {dpi:g} dpi",
        "Print at 100 % (no fit to page); measure a square and give it as --square-size (m).",
    ]
    text_h = max(round(0.004 * px_per_m), 8)  # letters about 4 mm high
    (_, h1), _ = cv2.getTextSize("Hg", cv2.FONT_HERSHEY_SIMPLEX, 1.0, 1)
    scale = text_h / max(h1, 1)
    thick = max(1, round(scale * 1.5))
    line_h = round(text_h * 1.8)
    longest = max(cv2.getTextSize(t, cv2.FONT_HERSHEY_SIMPLEX, scale, thick)[0][0] for t in caption_lines)
    width = max(bw + 2 * margin, longest + 2 * margin)
    height = bh + 2 * margin + line_h * len(caption_lines) + margin // 2
    sheet = np.full((height, width), 255, np.uint8)
    x0 = (width - bw) // 2
    sheet[margin : margin + bh, x0 : x0 + bw] = board
    y = margin + bh + margin // 2 + text_h
    for t in caption_lines:
        cv2.putText(sheet, t, (margin, y), cv2.FONT_HERSHEY_SIMPLEX, scale, (0,), thick, cv2.LINE_AA)
        y += line_h
    return sheet, "\n".join(caption_lines)


def png_bytes_with_dpi(image: NDArray[np.uint8], dpi: float) -> bytes:
    """PNG file bytes of ``image`` with a ``pHYs`` chunk, so that printers use ``dpi``."""
    ok, buf = cv2.imencode(".png", image)
    if not ok:
        raise ConfigError("cannot encode the board image as PNG")
    data = bytes(buf)
    ppm = round(dpi / _M_PER_INCH)
    body = b"pHYs" + struct.pack(">IIB", ppm, ppm, 1)
    chunk = struct.pack(">I", 9) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)
    ihdr_end = 8 + 4 + 4 + 13 + 4  # signature, IHDR length, type, 13 data bytes, CRC
    return data[:ihdr_end] + chunk + data[ihdr_end:]
