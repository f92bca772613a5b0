"""Tunable limits and thresholds of the tracker, as frozen dataclasses with documented defaults and units.

Nothing here depends on OpenCV or ROS. Every class can be built in code (ranges are checked in
``__post_init__``) or from a YAML mapping with :func:`load_settings` (unknown keys, wrong types, NaN and
out-of-range values are rejected with the key and the value in the message).

Entry points
------------
:class:`DetectorSettings`
    ArUco detection: thresholding windows, sub-pixel corner refinement, undistortion iterations.
:class:`CalibrationSettings`
    How many floor markers the camera-pose solve needs, and when it is rejected.
:class:`TrackerSettings`
    Region-of-interest tracking, full-frame search periods and the marker consistency check.
:class:`RenderSettings`, :class:`ImageEffects`
    The synthetic renderer's supersampling and floor, and the per-frame image degradations.
:class:`IntrinsicsSettings`
    What ``overhead-calibrate-intrinsics`` accepts: views, corners, image coverage, RMS.
:class:`ObstacleFilterSettings`
    The constant-velocity Kalman filter of the ``obstacle`` markers (people, foreign robots) and how
    long they are kept.
:class:`Settings`, :func:`load_settings`
    All of the above, loaded from one optional YAML file with sections ``detector``, ``calibration``,
    ``tracker``, ``render``, ``intrinsics`` and ``obstacles``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ._validate import check_ranges, from_mapping, load_yaml


def _m(**kw: float) -> dict[str, float]:
    return dict(kw)


@dataclass(frozen=True)
class DetectorSettings:
    """ArUco detector parameters (see ``cv2.aruco.DetectorParameters``).

    Attributes
    ----------
    adaptive_thresh_win_min_px, adaptive_thresh_win_max_px, adaptive_thresh_win_step_px : int
        Adaptive-threshold window sizes tried, px. The defaults (5, 15, 10) try 5 and 15 px windows:
        as reliable as OpenCV's (3, 23, 10) on 20-45 px markers and a third faster.
    min_marker_perimeter_rate : float
        Smallest marker perimeter accepted, as a fraction of the image's larger side (whole frames).
        0.03 of 1920 px is 58 px, i.e. markers of 14 px side and more; smaller rates let the noise of
        a textured floor through as candidates, which costs time.
    window_min_marker_perimeter_rate : float
        Smallest marker perimeter accepted inside a window, as a fraction of the window's larger side
        (windows are a few marker sizes wide, so this only rejects specks).
    window_pad_px : int
        Windows are padded by this many replicated pixels before detection (without it a marker near
        the edge of a small window is missed now and then), px.
    corner_refinement_win_size_px : int
        Largest half window of ``CORNER_REFINE_SUBPIX``, px.
    relative_corner_refinement_win : float
        Half window as a fraction of the marker's cell size (OpenCV >= 4.8 caps the window with it).
    corner_refinement_max_iterations : int
        Iterations of the sub-pixel refinement.
    corner_refinement_min_accuracy_px : float
        Refinement stops once a corner moves less than this, px.
    perspective_remove_pixel_per_cell : int
        Pixels per marker cell of the unwarped marker image whose bits are read (OpenCV's default 4).
        8 reads small or blurred markers much more reliably: on frames from an independent renderer
        (robot markers of 12-21 px, Gaussian blur of 1.5 px), 100 of 120 markers decoded against 68
        at 4, with no wrong id; corners (and so poses) do not depend on it.
    perspective_remove_ignored_margin_per_cell : float
        Fraction of each cell's margin ignored when its bit is read (OpenCV's default 0.13); 0.3
        keeps the blurred cell borders out of the vote.
    undistort_max_iterations : int
        Iterations of the point undistortion (OpenCV's default is a fixed 5, too few at frame corners).
    undistort_eps_px : float
        Convergence threshold of the point undistortion, px.
    """

    adaptive_thresh_win_min_px: int = field(default=5, metadata=_m(ge=3))
    adaptive_thresh_win_max_px: int = field(default=15, metadata=_m(ge=3))
    adaptive_thresh_win_step_px: int = field(default=10, metadata=_m(ge=1))
    min_marker_perimeter_rate: float = field(default=0.03, metadata=_m(gt=0.0, lt=4.0))
    window_min_marker_perimeter_rate: float = field(default=0.2, metadata=_m(gt=0.0, lt=4.0))
    window_pad_px: int = field(default=4, metadata=_m(ge=0))
    corner_refinement_win_size_px: int = field(default=5, metadata=_m(ge=1))
    relative_corner_refinement_win: float = field(default=0.5, metadata=_m(gt=0.0, le=1.0))
    corner_refinement_max_iterations: int = field(default=50, metadata=_m(ge=1))
    corner_refinement_min_accuracy_px: float = field(default=0.01, metadata=_m(gt=0.0))
    perspective_remove_pixel_per_cell: int = field(default=8, metadata=_m(ge=2, le=32))
    perspective_remove_ignored_margin_per_cell: float = field(default=0.3, metadata=_m(ge=0.0, lt=0.5))
    undistort_max_iterations: int = field(default=40, metadata=_m(ge=1))
    undistort_eps_px: float = field(default=1e-6, metadata=_m(gt=0.0))

    def __post_init__(self) -> None:
        check_ranges(self, "detector")


@dataclass(frozen=True)
class CalibrationSettings:
    """When the camera pose over the floor may be solved from floor markers, and when it is rejected.

    The solve needs at least ``min_floor_markers`` distinct floor markers whose centres are not close to
    one line: the smaller principal spread (standard deviation) of their centres must be at least
    ``min_spread_m``. One marker alone (4 coplanar corners spanning 15 cm seen from 3 m) leaves the
    camera's tilt poorly determined, and markers along one line leave the roll about that line to the
    foreshortening of single markers; three markers spread over the floor fix the plane.

    Attributes
    ----------
    min_floor_markers : int
        Fewest floor markers the solve accepts (default 3).
    min_spread_m : float
        Smallest principal standard deviation of the used marker centres, m (default 0.3).
    max_reprojection_rms_px : float
        A solve whose RMS corner reprojection error is above this is refused, px.
    outlier_marker_rms_px : float
        A floor marker whose own RMS reprojection error is above this is dropped (a moved marker) as
        long as enough markers remain, and the pose is solved again, px.
    outlier_marker_max_px : float
        ... and so is one with a corner further than this from its projection, px (one corner pulled
        3.7 px by a dark floor seam next to a marker printed without its white border left that
        marker's RMS at 1.8 px, under ``outlier_marker_rms_px``).
    """

    min_floor_markers: int = field(default=3, metadata=_m(ge=1))
    min_spread_m: float = field(default=0.3, metadata=_m(ge=0.0))
    max_reprojection_rms_px: float = field(default=3.0, metadata=_m(gt=0.0))
    outlier_marker_rms_px: float = field(default=2.0, metadata=_m(gt=0.0))
    outlier_marker_max_px: float = field(default=3.0, metadata=_m(gt=0.0))

    def __post_init__(self) -> None:
        check_ranges(self, "calibration")


@dataclass(frozen=True)
class TrackerSettings:
    """Region-of-interest tracking and consistency checks of :class:`overhead_tracker.tracker.Tracker`.

    Attributes
    ----------
    roi_tracking : bool
        Search small windows around the predicted robot markers instead of the whole frame.
    roi_margin_px : float
        Margin added on every side of a marker's predicted bounding box, px (below ~20 px, markers
        at the edge of their window are missed now and then).
    roi_speed_margin : float
        Extra margin per px of predicted image motion since the last frame (dimensionless).
    full_search_period_frames : int
        Search the whole frame at least every this many frames (picks up duplicated ids and refreshes
        the floor-marker reprojection check).
    lost_search_period_frames : int
        While a robot is missing, search the whole frame at most every this many frames (1: every frame).
        A tracked robot that is not found in its window is searched for in the whole frame at once
        (once: after that it is missing, and this period applies).
    max_marker_size_error : float
        A robot marker whose size measured on its plane differs from the configured size by more than
        this fraction is reported missing (wrong height or size in ``robots.yaml``, or a look-alike).
    """

    roi_tracking: bool = True
    roi_margin_px: float = field(default=24.0, metadata=_m(ge=0.0))
    roi_speed_margin: float = field(default=1.0, metadata=_m(ge=0.0))
    full_search_period_frames: int = field(default=30, metadata=_m(ge=1))
    lost_search_period_frames: int = field(default=3, metadata=_m(ge=1))
    max_marker_size_error: float = field(default=0.2, metadata=_m(gt=0.0))

    def __post_init__(self) -> None:
        check_ranges(self, "tracker")


@dataclass(frozen=True)
class RenderSettings:
    """Static rendering choices of :class:`overhead_tracker.render.SceneRenderer`.

    Attributes
    ----------
    supersample : int
        Each marker patch is rendered at this many sub-pixels per pixel and side, then area-averaged.
    bitmap_cell_px : int
        Pixels per marker cell in the source bitmap that is warped.
    plate_margin_cells : float
        White margin printed around every marker, in marker cells (its quiet zone).
    floor_gray : float
        Mean floor grey level, DN (0..255).
    floor_texture_dn : float
        Standard deviation of the floor's texture, DN.
    floor_texture_scale_px : float
        Gaussian blur of the texture noise (grain size), px.
    outline_gray : float
        Grey level of the arena's boundary tape, DN (drawn when the arena has an extent).
    outline_width_m : float
        Width of the boundary tape, m (0 draws none).
    motion_samples : int
        Sub-exposure renderings averaged for a robot that moves during the exposure.
    paper_dn, ink_dn : float
        Grey levels of the printed paper (quiet zone, white cells) and of the ink, DN.
    fov_margin : float
        Markers whose undistorted projection lies further outside the frame than this fraction of its
        size are not drawn (distortion polynomials are only valid inside the calibrated view).
    noise_fields : int
        Sensor noise is cut from this many stored unit-Gaussian fields (drawing 2 million normals per
        frame would cost ~20 ms), each ``noise_pad_px`` larger than the frame.
    noise_pad_px : int
        Largest random offset of the noise window, px.
    """

    supersample: int = field(default=4, metadata=_m(ge=1, le=16))
    bitmap_cell_px: int = field(default=24, metadata=_m(ge=2))
    plate_margin_cells: float = field(default=1.0, metadata=_m(ge=0.5))
    floor_gray: float = field(default=105.0, metadata=_m(ge=0.0, le=255.0))
    floor_texture_dn: float = field(default=10.0, metadata=_m(ge=0.0))
    floor_texture_scale_px: float = field(default=3.0, metadata=_m(gt=0.0))
    outline_gray: float = field(default=210.0, metadata=_m(ge=0.0, le=255.0))
    outline_width_m: float = field(default=0.05, metadata=_m(ge=0.0))
    motion_samples: int = field(default=7, metadata=_m(ge=2))
    paper_dn: float = field(default=235.0, metadata=_m(ge=0.0, le=255.0))
    ink_dn: float = field(default=20.0, metadata=_m(ge=0.0, le=255.0))
    fov_margin: float = field(default=0.15, metadata=_m(ge=0.0))
    noise_fields: int = field(default=2, metadata=_m(ge=1))
    noise_pad_px: int = field(default=64, metadata=_m(ge=0))

    def __post_init__(self) -> None:
        check_ranges(self, "render")


@dataclass(frozen=True)
class ImageEffects:
    """Per-frame image degradations of the synthetic camera (all off by default).

    Order of application: per-robot motion blur (while rendering), global linear blur, lighting
    (gain, gradient, offset, with per-frame jitter), Gaussian sensor noise, rounding to uint8.

    Attributes
    ----------
    exposure_s : float
        Exposure time, s; robots with a velocity are smeared over the distance they move in it.
    motion_blur_px : float
        Length of a global linear blur kernel (camera shake), px (0: none).
    motion_blur_angle_rad : float or None
        Direction of that blur in the image, rad; None draws one per frame.
    noise_sigma_dn : float
        Standard deviation of additive Gaussian sensor noise, DN.
    gain : float
        Multiplicative brightness (1: unchanged).
    offset_dn : float
        Additive brightness, DN.
    gradient_x, gradient_y : float
        Relative gain change from the left to the right edge and from the top to the bottom edge
        (0.3: the right edge 30 % brighter than the left, the centre unchanged).
    gain_jitter : float
        Per-frame uniform relative change of the gain, drawn in [-gain_jitter, gain_jitter].
    offset_jitter_dn : float
        Per-frame uniform change of the offset, DN.
    """

    exposure_s: float = field(default=0.0, metadata=_m(ge=0.0))
    motion_blur_px: float = field(default=0.0, metadata=_m(ge=0.0))
    motion_blur_angle_rad: float | None = None
    noise_sigma_dn: float = field(default=0.0, metadata=_m(ge=0.0))
    gain: float = field(default=1.0, metadata=_m(gt=0.0))
    offset_dn: float = field(default=0.0, metadata=_m(ge=-255.0, le=255.0))
    gradient_x: float = field(default=0.0, metadata=_m(ge=-2.0, le=2.0))
    gradient_y: float = field(default=0.0, metadata=_m(ge=-2.0, le=2.0))
    gain_jitter: float = field(default=0.0, metadata=_m(ge=0.0, lt=1.0))
    offset_jitter_dn: float = field(default=0.0, metadata=_m(ge=0.0))

    def __post_init__(self) -> None:
        check_ranges(self, "effects")

    @property
    def is_identity(self) -> bool:
        """True when no effect changes the image."""
        return self == ImageEffects()


@dataclass(frozen=True)
class IntrinsicsSettings:
    """When ``overhead-calibrate-intrinsics`` accepts a set of ChArUco views, and when it refuses it.

    Coverage is measured on the distorted image: the detected ChArUco corners of all usable views are
    binned into a ``coverage_cols`` x ``coverage_rows`` grid, and counted in the four *corner zones*
    (the rectangles within ``corner_zone`` of the width and of the height from each image corner),
    where lens distortion is largest and least constrained by views near the centre.

    Attributes
    ----------
    min_views : int
        Fewest usable views calibrated from (default 10).
    min_corners_per_view : int
        A view needs at least this many ChArUco corners, not all on one line, to be usable.
    max_rms_px : float
        A calibration whose RMS reprojection error is above this is refused, px.
    corner_zone : float
        Size of each corner zone as a fraction of the image width and height.
    min_corner_zone_points : int
        Each of the four corner zones must hold at least this many detected corners (over all views).
    coverage_cols, coverage_rows : int
        Grid of the reported coverage.
    target_coverage : float
        Live capture (``--device``) stops once this fraction of the grid's cells hold a corner (and the
        views and corner zones are enough).
    outlier_view_factor : float
        After a first solve, views whose RMS error is above this many times the median view's (and
        above ``max_rms_px``) are dropped once and the camera solved again, while ``min_views`` remain.
    novelty_px : float
        Live capture saves a view automatically only if its corners moved at least this far (median
        over the corners shared with every view already saved), px.
    """

    min_views: int = field(default=10, metadata=_m(ge=3))
    min_corners_per_view: int = field(default=8, metadata=_m(ge=6))
    max_rms_px: float = field(default=1.0, metadata=_m(gt=0.0))
    corner_zone: float = field(default=0.2, metadata=_m(gt=0.0, le=0.5))
    min_corner_zone_points: int = field(default=4, metadata=_m(ge=1))
    coverage_cols: int = field(default=8, metadata=_m(ge=2, le=64))
    coverage_rows: int = field(default=6, metadata=_m(ge=2, le=64))
    target_coverage: float = field(default=0.7, metadata=_m(gt=0.0, le=1.0))
    outlier_view_factor: float = field(default=3.0, metadata=_m(gt=1.0))
    novelty_px: float = field(default=60.0, metadata=_m(ge=0.0))

    def __post_init__(self) -> None:
        check_ranges(self, "intrinsics")


@dataclass(frozen=True)
class ObstacleFilterSettings:
    """How the tracker follows its ``obstacle`` markers (:class:`overhead_tracker.obstacles.ObstacleTracker`).

    Each marker's floor position goes through a constant-velocity Kalman filter
    (:class:`overhead_tracker.kalman.ConstantVelocityFilter`); its position and velocity go to the
    planner on ``/formation/obstacles`` as a moving disc.

    Attributes
    ----------
    acceleration_noise_mps2 : float
        Standard deviation of the unmodelled acceleration (white noise), m/s^2: how quickly a person
        changes pace (1: a walk that starts and stops within a second or so).
    position_noise_m : float
        Standard deviation of a measured marker position, m (a marker carried by a person sways).
    initial_speed_m_s : float
        Standard deviation of the velocity before the second sighting, m/s.
    lifetime_s : float
        An obstacle not seen for this long is forgotten (by the planner too: it is the markers'
        ``lifetime``), s.
    """

    acceleration_noise_mps2: float = field(default=1.0, metadata=_m(gt=0.0, le=100.0))
    position_noise_m: float = field(default=0.01, metadata=_m(gt=0.0, le=1.0))
    initial_speed_m_s: float = field(default=1.0, metadata=_m(gt=0.0, le=10.0))
    lifetime_s: float = field(default=1.0, metadata=_m(gt=0.0, le=60.0))

    def __post_init__(self) -> None:
        check_ranges(self, "obstacles")


@dataclass(frozen=True)
class Settings:
    """All tunables of one tracker run."""

    detector: DetectorSettings = DetectorSettings()
    calibration: CalibrationSettings = CalibrationSettings()
    tracker: TrackerSettings = TrackerSettings()
    render: RenderSettings = RenderSettings()
    intrinsics: IntrinsicsSettings = IntrinsicsSettings()
    obstacles: ObstacleFilterSettings = ObstacleFilterSettings()


def load_settings(path: str | Path | None) -> Settings:
    """Settings from an optional YAML file (sections ``detector``, ``calibration``, ``tracker``, ``render``,
    ``intrinsics``, ``obstacles``).

    Parameters
    ----------
    path : path or None
        None gives the defaults.

    Raises
    ------
    ConfigError
        Naming the key and the value of anything malformed.
    """
    if path is None:
        return Settings()
    return from_mapping(Settings, load_yaml(path), str(path))
