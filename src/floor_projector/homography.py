"""The floor -> projector homography: calibration pattern, solve, file (numpy/OpenCV; no ROS).

A projector that looks at the (flat) floor maps floor points to its pixels by a homography
``[u, v, 1]^T ~ H [x, y, 1]^T`` (``x, y`` in metres in the ``world`` frame, ``u, v`` projector pixels,
pixel centres at integers as in OpenCV). It is calibrated with the overhead camera:

1. the projector shows :func:`pattern_image` (``formation-projector-calibrate pattern``): a grid of
   ArUco markers of a dictionary of their own (default ``DICT_5X5_100``, not the tracker's
   ``DICT_4X4_50``), each on a white quiet zone, on black; :func:`pattern_corners` gives their corners
   in projector pixels;
2. the overhead camera takes one frame of the floor with the pattern on it;
3. :func:`solve_homography` detects the markers in the frame, turns their corners into floor
   coordinates with the tracker's calibration (intrinsics: ``CameraModel.undistort``; camera pose over
   the floor: ``CAL.yaml`` of ``overhead-calibrate``; viewing rays meet the floor ``z = 0``), and fits
   ``H`` to the (floor, projector) corner pairs: RANSAC, then least squares with Levenberg-Marquardt
   refinement on the inliers; a marker with a corner off by more than ``ransac_px`` is dropped whole.

``H`` is scaled so that ``w = H[2] . (x, y, 1) = 1`` at the centre of the calibration markers; points
with ``w <= 0`` lie behind the projector's horizon (never on the lit floor).

``PROJECTOR.yaml`` (:func:`save_homography`, :func:`load_homography`; this one from the synthetic lab of
:func:`floor_projector.synthetic.synthetic_lab`)::

    projector_width: 1920
    projector_height: 1080
    homography:
    - [350.050742108, 31.4838807531, 852.834636712]
    - [19.4499863294, -320.261743267, 594.755021635]
    - [0.0168958074551, 0.0238054743654, 0.999480395698]
    reprojection_rms_px: 0.4165
    reprojection_max_px: 0.961
    floor_rms_mm: 1.246
    floor_max_mm: 2.928
    markers_used: [0, 1, 3, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 18, 19, 20, 21, 22]
    markers_rejected: [23]
    camera_name: synthetic_overhead
    pattern: {dictionary: DICT_5X5_100, columns: 6, rows: 4, marker_px: 180, quiet_cells: 1.0,
      first_id: 0}

Entry points: :class:`PatternSettings`, :func:`pattern_corners`, :func:`pattern_image`,
:class:`SolveSettings`, :func:`solve_homography`, :class:`FloorHomography`, :func:`save_homography`,
:func:`load_homography`, :func:`homography_from_mapping`.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray

from formation_planner.config import Validator
from overhead_tracker.camera import CameraModel, CameraPose, intersect_rays_with_plane
from overhead_tracker.config import dictionary_size
from overhead_tracker.detection import MarkerDetection
from overhead_tracker.exceptions import ConfigError, GeometryError

from .exceptions import ProjectorCalibrationError, ProjectorConfigError

FloatArray = NDArray[np.float64]
_v = Validator(ProjectorConfigError)

_FILE_KEYS = {
    "projector_width",
    "projector_height",
    "homography",
    "reprojection_rms_px",
    "reprojection_max_px",
    "floor_rms_mm",
    "floor_max_mm",
    "markers_used",
    "markers_rejected",
    "camera_name",
    "pattern",
}


@dataclass(frozen=True)
class PatternSettings:
    """The calibration pattern: ``columns`` x ``rows`` markers ``first_id``.. of ``dictionary``, each
    ``marker_px`` wide (black square) on a white quiet zone of ``quiet_cells`` cells, centred in its
    cell of the ``width_px`` x ``height_px`` projector image, on black."""

    width_px: int = field(default=1920, metadata={"ge": 64})
    height_px: int = field(default=1080, metadata={"ge": 64})
    dictionary: str = "DICT_5X5_100"
    columns: int = field(default=6, metadata={"ge": 2})
    rows: int = field(default=4, metadata={"ge": 2})
    marker_px: int = field(default=180, metadata={"ge": 16})
    quiet_cells: float = field(default=1.0, metadata={"ge": 0.5})
    first_id: int = field(default=0, metadata={"ge": 0})

    def validate(self, where: str = "pattern") -> None:
        """Raise :class:`ProjectorConfigError` for a bad dictionary, too many markers, or markers that
        do not fit their cells."""
        _v.check_ranges(self, where)
        try:
            n = dictionary_size(self.dictionary, f"{where}: dictionary")
        except ConfigError as ex:
            raise ProjectorConfigError(str(ex)) from None
        last = self.first_id + self.columns * self.rows - 1
        if last >= n:
            raise ProjectorConfigError(
                f"{where}: {self.columns}x{self.rows} markers from id {self.first_id} need ids up to {last}, "
                f"but {self.dictionary} has ids 0..{n - 1}"
            )
        cells = _marker_cells(self.dictionary)
        plate = self.marker_px * (1.0 + 2.0 * self.quiet_cells / cells)
        cw, ch = self.width_px / self.columns, self.height_px / self.rows
        if plate > min(cw, ch):
            raise ProjectorConfigError(
                f"{where}: a marker of {self.marker_px} px with its quiet zone ({plate:.0f} px) does not fit "
                f"its {cw:.0f}x{ch:.0f} px cell ({self.columns}x{self.rows} cells on "
                f"{self.width_px}x{self.height_px} px)"
            )

    @property
    def ids(self) -> tuple[int, ...]:
        return tuple(range(self.first_id, self.first_id + self.columns * self.rows))


def _marker_cells(dictionary: str) -> int:
    """Cells across a marker of ``dictionary`` with its black border (``DICT_5X5_*``: 7)."""
    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary.upper()))
    return int(d.markerSize) + 2


def pattern_corners(p: PatternSettings) -> dict[int, FloatArray]:
    """``{marker id: corners (4, 2)}`` in projector pixels (ArUco order: top-left, top-right,
    bottom-right, bottom-left of the black square as displayed; pixel centres at integers)."""
    out: dict[int, FloatArray] = {}
    cw, ch = p.width_px / p.columns, p.height_px / p.rows
    for k, mid in enumerate(p.ids):
        r, c = divmod(k, p.columns)
        x0 = round((c + 0.5) * cw - 0.5 * p.marker_px)
        y0 = round((r + 0.5) * ch - 0.5 * p.marker_px)
        s = p.marker_px
        out[mid] = np.array(
            [
                [x0 - 0.5, y0 - 0.5],
                [x0 + s - 0.5, y0 - 0.5],
                [x0 + s - 0.5, y0 + s - 0.5],
                [x0 - 0.5, y0 + s - 0.5],
            ]
        )
    return out


def pattern_image(p: PatternSettings) -> NDArray[np.uint8]:
    """The pattern as the projector shows it: uint8 grey, shape (height_px, width_px)."""
    p.validate()
    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, p.dictionary.upper()))
    img = np.zeros((p.height_px, p.width_px), dtype=np.uint8)
    cell_px = p.marker_px / _marker_cells(p.dictionary)
    q = round(p.quiet_cells * cell_px)
    for mid, c in pattern_corners(p).items():
        x0, y0 = round(c[0, 0] + 0.5), round(c[0, 1] + 0.5)
        s = p.marker_px
        img[y0 - q : y0 + s + q, x0 - q : x0 + s + q] = 255
        img[y0 : y0 + s, x0 : x0 + s] = cv2.aruco.generateImageMarker(d, mid, s)
    return img


@dataclass(frozen=True)
class SolveSettings:
    """What :func:`solve_homography` needs and accepts.

    Attributes
    ----------
    min_markers : int
        Distinct pattern markers that must be seen (4 corners each).
    min_spread_m : float
        Smaller principal standard deviation of the seen markers' floor centres (not all on a line), m.
    ransac_px : float
        A corner farther than this from the RANSAC fit is an outlier (its marker is dropped), px.
    max_rms_px : float
        The solve is refused when its RMS reprojection error exceeds this, px.
    """

    min_markers: int = field(default=4, metadata={"ge": 4})
    min_spread_m: float = field(default=0.2, metadata={"gt": 0.0})
    ransac_px: float = field(default=3.0, metadata={"gt": 0.0})
    max_rms_px: float = field(default=2.0, metadata={"gt": 0.0})


class FloorHomography:
    """Floor (m) -> projector (px) homography of a ``width_px`` x ``height_px`` projector.

    Parameters
    ----------
    matrix : array_like, shape (3, 3)
    width_px, height_px : int

    Raises
    ------
    ProjectorConfigError
        For a matrix that is not 3x3, not finite, or singular.
    """

    def __init__(self, matrix: ArrayLike, width_px: int, height_px: int) -> None:
        h = np.asarray(matrix, dtype=np.float64)
        if h.shape != (3, 3):
            raise ProjectorConfigError(f"homography must be 3x3, got shape {h.shape}")
        if not np.all(np.isfinite(h)):
            raise ProjectorConfigError(f"homography has NaN or infinite entries: {h.tolist()}")
        sv = np.linalg.svd(h, compute_uv=False)
        if not sv[-1] > 1e-12 * sv[0]:
            raise ProjectorConfigError(f"homography is singular (singular values {sv.tolist()})")
        if width_px <= 0 or height_px <= 0:
            raise ProjectorConfigError(f"projector size must be positive, got {width_px}x{height_px}")
        self.matrix: FloatArray = h
        self.inverse: FloatArray = np.asarray(np.linalg.inv(h), dtype=np.float64)
        self.width_px = int(width_px)
        self.height_px = int(height_px)

    def to_projector(self, floor_xy: ArrayLike) -> tuple[FloatArray, NDArray[np.bool_]]:
        """Projector pixels (N, 2) of floor points (N, 2) m, and which of them are in front (w > 0)."""
        p = np.asarray(floor_xy, dtype=np.float64).reshape(-1, 2)
        q = np.column_stack([p, np.ones(len(p))]) @ self.matrix.T
        w = q[:, 2]
        ok = w > 1e-9
        uv = q[:, :2] / np.where(ok, w, 1.0)[:, None]
        return np.asarray(uv), np.asarray(ok)

    def to_floor(self, pixels: ArrayLike) -> FloatArray:
        """Floor points (N, 2) m of projector pixels (N, 2)."""
        p = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        q = np.column_stack([p, np.ones(len(p))]) @ self.inverse.T
        return np.asarray(q[:, :2] / q[:, 2:3])

    def px_per_m(self, floor_xy: Sequence[float]) -> float:
        """Local scale at a floor point: the square root of the mapping's Jacobian determinant, px/m."""
        x, y = float(floor_xy[0]), float(floor_xy[1])
        eps = 1e-3
        uv, _ = self.to_projector([[x, y], [x + eps, y], [x, y + eps]])
        j = np.column_stack([uv[1] - uv[0], uv[2] - uv[0]]) / eps
        return float(math.sqrt(abs(np.linalg.det(j))))

    def floor_footprint(self) -> FloatArray:
        """The floor quadrilateral the projector lights (its image corners on the floor), (4, 2) m."""
        w, h = self.width_px, self.height_px
        return self.to_floor([[-0.5, -0.5], [w - 0.5, -0.5], [w - 0.5, h - 0.5], [-0.5, h - 0.5]])


@dataclass(frozen=True)
class HomographyCalibration:
    """A solved homography and how well it fits (errors over the corners of the markers used).

    Attributes
    ----------
    homography : FloorHomography
    rms_px, max_px : float
        Distance between the corners' known projector pixels and their floor points mapped by ``H``, px.
    floor_rms_mm, floor_max_mm : float
        Distance between the corners' floor points (from the camera) and their projector pixels mapped
        back by ``H^-1``, mm.
    markers_used, markers_rejected : tuple of int
        Pattern markers used, and those seen but dropped (outliers, or seen twice).
    """

    homography: FloorHomography
    rms_px: float
    max_px: float
    floor_rms_mm: float
    floor_max_mm: float
    markers_used: tuple[int, ...]
    markers_rejected: tuple[int, ...]


def floor_points(
    camera: CameraModel, pose: CameraPose, pixels: ArrayLike, undistort_iterations: int = 40
) -> FloatArray:
    """Floor points (N, 2) m where the viewing rays of distorted camera pixels (N, 2) meet ``z = 0``."""
    try:
        xyz = intersect_rays_with_plane(pose, camera.undistort(pixels, undistort_iterations), 0.0)
    except GeometryError as ex:
        raise ProjectorCalibrationError(f"camera pixels do not see the floor: {ex}") from None
    return np.asarray(xyz[:, :2])


def _spread(centres: FloatArray) -> float:
    if len(centres) < 2:
        return 0.0
    sv = np.linalg.svd(centres - centres.mean(axis=0), compute_uv=False)
    return float(sv[-1] / math.sqrt(len(centres))) if len(sv) == 2 else 0.0


def _fit(floor: FloatArray, proj: FloatArray, method: int, thr: float) -> tuple[FloatArray, FloatArray]:
    h, mask = cv2.findHomography(floor.astype(np.float64), proj.astype(np.float64), method, thr)
    if h is None:
        raise ProjectorCalibrationError(f"findHomography found no homography for {len(floor)} corners")
    m = np.ones(len(floor)) if mask is None else np.asarray(mask).ravel()
    return np.asarray(h, dtype=np.float64), np.asarray(m, dtype=np.float64)


def solve_homography(
    camera: CameraModel,
    camera_pose: CameraPose,
    detections: Sequence[MarkerDetection],
    pattern: PatternSettings,
    settings: SolveSettings | None = None,
) -> HomographyCalibration:
    """Solve the floor -> projector homography from one camera frame of the projected pattern.

    Parameters
    ----------
    camera : CameraModel
        The overhead camera's intrinsics (``camera.yaml``).
    camera_pose : CameraPose
        Its pose over the floor (``CAL.yaml`` of ``overhead-calibrate``).
    detections : sequence of MarkerDetection
        Markers of the pattern's dictionary found in the frame (others are ignored).
    pattern : PatternSettings
        The pattern the projector showed.
    settings : SolveSettings

    Raises
    ------
    ProjectorCalibrationError
        Fewer than ``min_markers`` usable markers, markers nearly on one line, or an RMS error above
        ``max_rms_px`` (the message gives the figures).
    """
    s = settings or SolveSettings()
    pattern.validate()
    known = pattern_corners(pattern)
    counts = Counter(d.marker_id for d in detections if d.marker_id in known)
    dup = sorted(i for i, n in counts.items() if n > 1)
    seen = {d.marker_id: d for d in detections if counts.get(d.marker_id) == 1}
    ids = sorted(seen)
    need = f"needs >= {s.min_markers} pattern markers not on one line (spread >= {s.min_spread_m:g} m)"
    if len(ids) < s.min_markers:
        raise ProjectorCalibrationError(
            f"projector homography {need}; the camera saw {len(ids)} of {len(known)} ({ids})"
            + (f"; seen twice and not used: {dup}" if dup else "")
        )
    floor = {i: floor_points(camera, camera_pose, seen[i].corners_px) for i in ids}
    rejected = list(dup)
    f_all = np.vstack([floor[i] for i in ids])
    p_all = np.vstack([known[i] for i in ids])
    _, mask = _fit(f_all, p_all, cv2.RANSAC, s.ransac_px)
    keep = [i for k, i in enumerate(ids) if mask[4 * k : 4 * k + 4].all()]
    rejected += [i for i in ids if i not in keep]
    centres = np.array([floor[i].mean(axis=0) for i in keep]).reshape(-1, 2)
    if len(keep) < s.min_markers or _spread(centres) < s.min_spread_m:
        raise ProjectorCalibrationError(
            f"projector homography {need}; {len(keep)} usable of {len(ids)} seen ({keep}), "
            f"spread {_spread(centres):.3f} m; rejected as outliers: {sorted(set(rejected) - set(dup))}"
        )
    f_in = np.vstack([floor[i] for i in keep])
    p_in = np.vstack([known[i] for i in keep])
    h, _ = _fit(f_in, p_in, 0, 0.0)
    c = f_in.mean(axis=0)
    w = float(h[2] @ np.array([c[0], c[1], 1.0]))
    h = h / w  # w = 1 at the markers' centre: the lit floor has w > 0
    hom = FloorHomography(h, pattern.width_px, pattern.height_px)
    uv, _ = hom.to_projector(f_in)
    d_px = np.linalg.norm(uv - p_in, axis=1)
    d_mm = 1000.0 * np.linalg.norm(hom.to_floor(p_in) - f_in, axis=1)
    rms = float(np.sqrt(np.mean(d_px**2)))
    if rms > s.max_rms_px:
        raise ProjectorCalibrationError(
            f"projector homography rejected: RMS reprojection error {rms:.2f} px over markers {keep} exceeds "
            f"max_rms_px = {s.max_rms_px:g} px (a camera calibration that does not fit, or a floor that "
            "is not flat)"
        )
    return HomographyCalibration(
        hom,
        rms,
        float(d_px.max()),
        float(np.sqrt(np.mean(d_mm**2))),
        float(d_mm.max()),
        tuple(keep),
        tuple(sorted(rejected)),
    )


# --- the file -------------------------------------------------------------------------------------------


def calibration_to_mapping(
    cal: HomographyCalibration, pattern: PatternSettings, camera_name: str = ""
) -> dict[str, Any]:
    """The ``PROJECTOR.yaml`` mapping of a solve."""
    h = cal.homography
    pat = asdict(pattern)
    pat.pop("width_px")
    pat.pop("height_px")
    return {
        "projector_width": h.width_px,
        "projector_height": h.height_px,
        "homography": [[float(f"{v:.12g}") for v in row] for row in h.matrix],
        "reprojection_rms_px": round(cal.rms_px, 4),
        "reprojection_max_px": round(cal.max_px, 4),
        "floor_rms_mm": round(cal.floor_rms_mm, 3),
        "floor_max_mm": round(cal.floor_max_mm, 3),
        "markers_used": [int(i) for i in cal.markers_used],
        "markers_rejected": [int(i) for i in cal.markers_rejected],
        "camera_name": camera_name,
        "pattern": pat,
    }


def save_homography(
    path: str | Path, cal: HomographyCalibration, pattern: PatternSettings, camera_name: str = ""
) -> None:
    """Write ``PROJECTOR.yaml`` (format in the module docstring)."""
    header = (
        "# Floor -> projector homography: [u, v, 1]^T ~ H [x, y, 1]^T, x, y floor metres (world frame),\n"
        "# u, v projector pixels (pixel centres at integers). Written by formation-projector-calibrate.\n"
    )
    Path(path).write_text(
        header
        + yaml.safe_dump(
            calibration_to_mapping(cal, pattern, camera_name), sort_keys=False, default_flow_style=None
        )
    )


def homography_from_mapping(data: Mapping[str, Any], where: str = "PROJECTOR.yaml") -> FloorHomography:
    """Validate a ``PROJECTOR.yaml`` mapping.

    Raises
    ------
    ProjectorConfigError
        Unknown or missing keys, a size that is not a positive integer, a homography that is not 3x3
        finite numbers or is singular (every message names the file and the key).
    """
    _v.check_keys(data, _FILE_KEYS, where, required=("projector_width", "projector_height", "homography"))
    w = _v.as_int(data["projector_width"], f"{where}: projector_width", gt=0)
    h = _v.as_int(data["projector_height"], f"{where}: projector_height", gt=0)
    rows = data["homography"]
    if not isinstance(rows, list) or len(rows) != 3:
        raise ProjectorConfigError(f"{where}: homography must be 3 rows of 3 numbers, got {rows!r}")
    m = [_v.as_vector(r, f"{where}: homography[{i}]", 3) for i, r in enumerate(rows)]
    try:
        return FloorHomography(m, w, h)
    except ProjectorConfigError as ex:
        raise ProjectorConfigError(f"{where}: {ex}") from None


def load_homography(path: str | Path) -> FloorHomography:
    """Read and validate ``PROJECTOR.yaml``."""
    return homography_from_mapping(_v.load_yaml(path), str(path))
