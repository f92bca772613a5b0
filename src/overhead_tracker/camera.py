"""Pinhole + lens-distortion camera model, camera pose over the floor, and viewing rays.

Conventions
-----------
Pixel coordinates ``(u, v)`` put the centre of pixel ``(row, col)`` at ``(col, row)`` (OpenCV). The camera
frame is OpenCV's (x right, y down, z along the optical axis). A :class:`CameraPose` maps world points
to the camera frame, ``X_c = R X_w + t``, the convention of ``cv2.solvePnP`` (``rvec`` is ``R`` as a
Rodrigues vector).

Files
-----
Intrinsics use the standard ROS camera-calibration YAML (``camera_calibration`` / ``camera_info_manager``)::

    image_width: 1920
    image_height: 1080
    camera_name: overhead
    camera_matrix: {rows: 3, cols: 3, data: [fx, 0, cx, 0, fy, cy, 0, 0, 1]}
    distortion_model: plumb_bob            # or rational_polynomial
    distortion_coefficients: {rows: 1, cols: 5, data: [k1, k2, p1, p2, k3]}
    rectification_matrix: {rows: 3, cols: 3, data: [...]}   # optional, checked, unused (monocular)
    projection_matrix: {rows: 3, cols: 4, data: [...]}      # optional, checked, unused (raw images)

The tracker works on raw (distorted) images with ``camera_matrix`` and ``distortion_coefficients``.
For images that are already rectified, give zero distortion and the rectified camera matrix.

Entry points
------------
:func:`load_camera`, :func:`camera_from_mapping`
    Read and validate the calibration YAML into a :class:`CameraModel`.
:func:`camera_from_camera_info`
    The same from the fields of a ``sensor_msgs/CameraInfo`` (what a ROS camera driver publishes).
:func:`save_camera`, :func:`camera_yaml`
    Write a :class:`CameraModel` as the calibration YAML.
:class:`CameraModel`
    ``project`` (world points to distorted pixels), ``undistort`` (pixels to normalised coordinates),
    ``check_image`` (frame size against the calibration), ``scaled`` (a camera at another resolution).
:class:`CameraPose`
    The extrinsic: ``rotation``, ``translation``, ``center_world``, :meth:`CameraPose.looking_down`.
:func:`intersect_rays_with_plane`
    World points where the viewing rays of pixels meet a horizontal plane ``z = height``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray

from ._validate import as_int, as_mapping, as_str, check_keys, load_yaml, write_text
from .exceptions import ConfigError, GeometryError, ImageSizeError

#: Distortion models the tracker accepts, and the coefficient counts OpenCV accepts for each.
DISTORTION_MODELS: dict[str, tuple[int, ...]] = {
    "plumb_bob": (4, 5),
    "rational_polynomial": (8, 12, 14),
}

_CAMERA_KEYS = {
    "image_width",
    "image_height",
    "camera_name",
    "camera_matrix",
    "distortion_model",
    "distortion_coefficients",
    "rectification_matrix",
    "projection_matrix",
}


def _matrix(
    value: Any, where: str, shape: tuple[int, int] | None, rows_cols_any: bool = False
) -> NDArray[np.float64]:
    """A ROS YAML matrix ``{rows, cols, data}`` with the expected shape, finite entries."""
    m = as_mapping(value, where)
    check_keys(m, {"rows", "cols", "data"}, where, required=("rows", "cols", "data"))
    rows = as_int(m["rows"], f"{where}.rows", ge=1)
    cols = as_int(m["cols"], f"{where}.cols", ge=1)
    if shape is not None and (rows, cols) != shape:
        raise ConfigError(f"{where} must be {shape[0]}x{shape[1]}, got rows={rows} cols={cols}")
    data = m["data"]
    if not isinstance(data, (list, tuple)) or len(data) != rows * cols:
        n = len(data) if isinstance(data, (list, tuple)) else data
        raise ConfigError(f"{where}.data must hold rows*cols = {rows * cols} numbers, got {n!r}")
    arr = np.empty(rows * cols)
    for i, x in enumerate(data):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(float(x)):
            raise ConfigError(f"{where}.data[{i}] must be a finite number, got {x!r}")
        arr[i] = float(x)
    return arr.reshape(rows, cols)


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics of one camera: pinhole matrix and lens distortion (immutable).

    Attributes
    ----------
    name : str
        ``camera_name`` of the calibration file.
    width_px, height_px : int
        Image size the calibration is valid for, px.
    matrix : tuple of 9 floats
        Row-major camera matrix ``[fx, 0, cx, 0, fy, cy, 0, 0, 1]``, px.
    distortion_model : str
        ``plumb_bob`` or ``rational_polynomial``.
    distortion : tuple of floats
        OpenCV distortion coefficients ``(k1, k2, p1, p2[, k3[, k4, k5, k6[, ...]]])``.
    """

    name: str
    width_px: int
    height_px: int
    matrix: tuple[float, ...]
    distortion_model: str
    distortion: tuple[float, ...]

    @property
    def K(self) -> NDArray[np.float64]:
        """Camera matrix, shape (3, 3), px."""
        return np.array(self.matrix, dtype=np.float64).reshape(3, 3)

    @property
    def dist(self) -> NDArray[np.float64]:
        """Distortion coefficients, shape (n,)."""
        return np.array(self.distortion, dtype=np.float64)

    @property
    def focal_px(self) -> float:
        """Mean focal length, px."""
        return 0.5 * (self.matrix[0] + self.matrix[4])

    def check_image(self, shape: tuple[int, ...], what: str = "frame") -> None:
        """Raise :class:`ImageSizeError` unless an image of ``shape`` (rows, cols[, ch]) fits this camera."""
        h, w = int(shape[0]), int(shape[1])
        if (w, h) != (self.width_px, self.height_px):
            raise ImageSizeError(
                f"{what} is {w}x{h} px but the camera calibration {self.name!r} is for "
                f"image_width x image_height = {self.width_px}x{self.height_px} px"
            )

    def project(self, pose: CameraPose, points_world: ArrayLike) -> NDArray[np.float64]:
        """Distorted pixel coordinates of world points.

        Parameters
        ----------
        pose : CameraPose
            World to camera transform.
        points_world : array_like, shape (N, 3), m

        Returns
        -------
        ndarray, shape (N, 2), px
        """
        pts = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
        if len(pts) == 0:
            return np.zeros((0, 2))
        uv, _ = cv2.projectPoints(pts, np.asarray(pose.rvec), np.asarray(pose.tvec), self.K, self.dist)
        return np.asarray(uv, dtype=np.float64).reshape(-1, 2)

    def undistort(
        self, pixels: ArrayLike, max_iterations: int = 40, eps_px: float = 1e-6
    ) -> NDArray[np.float64]:
        """Normalised, undistorted image coordinates ``(x/z, y/z)`` of distorted pixels.

        Parameters
        ----------
        pixels : array_like, shape (N, 2), px
        max_iterations : int
            Iterations of OpenCV's fixed-point undistortion (its default of 5 is too few at the corners).
        eps_px : float
            Stop once the reprojection change is below this, px.

        Returns
        -------
        ndarray, shape (N, 2), dimensionless
        """
        px = np.asarray(pixels, dtype=np.float64).reshape(-1, 1, 2)
        if len(px) == 0:
            return np.zeros((0, 2))
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, int(max_iterations), float(eps_px))
        out = cv2.undistortPoints(px, self.K, self.dist, None, None, None, crit)
        return np.asarray(out, dtype=np.float64).reshape(-1, 2)

    def scaled(self, factor: float) -> CameraModel:
        """The same lens on a sensor resampled by ``factor`` (0.5: half the width and height).

        Distortion coefficients act on normalised coordinates, so they are unchanged.
        """
        if not factor > 0:
            raise ConfigError(f"scale factor must be > 0, got {factor!r}")
        k = self.K.copy()
        k[0, 0] *= factor
        k[1, 1] *= factor
        k[0, 1] *= factor
        # Pixel centres: u' + 0.5 = factor * (u + 0.5).
        k[0, 2] = factor * (k[0, 2] + 0.5) - 0.5
        k[1, 2] = factor * (k[1, 2] + 0.5) - 0.5
        return replace(
            self,
            width_px=round(self.width_px * factor),
            height_px=round(self.height_px * factor),
            matrix=tuple(float(x) for x in k.ravel()),
        )

    def to_mapping(self) -> dict[str, Any]:
        """This camera in the ROS calibration YAML layout."""
        p = np.hstack([self.K, np.zeros((3, 1))])
        return {
            "image_width": self.width_px,
            "image_height": self.height_px,
            "camera_name": self.name,
            "camera_matrix": {"rows": 3, "cols": 3, "data": [float(x) for x in self.matrix]},
            "distortion_model": self.distortion_model,
            "distortion_coefficients": {
                "rows": 1,
                "cols": len(self.distortion),
                "data": [float(x) for x in self.distortion],
            },
            "rectification_matrix": {"rows": 3, "cols": 3, "data": [float(x) for x in np.eye(3).ravel()]},
            "projection_matrix": {"rows": 3, "cols": 4, "data": [float(x) for x in p.ravel()]},
        }


def camera_from_mapping(data: Mapping[str, Any], where: str = "camera.yaml") -> CameraModel:
    """Validate a ROS camera-calibration mapping (layout in the module docstring).

    Raises
    ------
    ConfigError
        Missing keys, wrong matrix sizes, NaN, non-positive focal lengths or image size, an unsupported
        distortion model or a coefficient count that does not fit it.
    """
    check_keys(
        data,
        _CAMERA_KEYS,
        where,
        required=("image_width", "image_height", "camera_matrix", "distortion_coefficients"),
    )
    width = as_int(data["image_width"], f"{where}: image_width", gt=0)
    height = as_int(data["image_height"], f"{where}: image_height", gt=0)
    name = as_str(data.get("camera_name", Path(where).stem), f"{where}: camera_name")
    k = _matrix(data["camera_matrix"], f"{where}: camera_matrix", (3, 3))
    if not (k[0, 0] > 0 and k[1, 1] > 0):
        raise ConfigError(
            f"{where}: camera_matrix must have fx > 0 and fy > 0, got fx={k[0, 0]} fy={k[1, 1]}"
        )
    if not np.allclose(k[2], [0.0, 0.0, 1.0]) or k[1, 0] != 0.0:
        raise ConfigError(
            f"{where}: camera_matrix must be [fx, s, cx, 0, fy, cy, 0, 0, 1], got {k.ravel().tolist()}"
        )
    model = as_str(data.get("distortion_model", "plumb_bob"), f"{where}: distortion_model")
    if model not in DISTORTION_MODELS:
        raise ConfigError(
            f"{where}: distortion_model {model!r} is not supported; use one of {sorted(DISTORTION_MODELS)}"
        )
    d = _matrix(data["distortion_coefficients"], f"{where}: distortion_coefficients", None)
    if d.shape[0] != 1 and d.shape[1] != 1:
        raise ConfigError(f"{where}: distortion_coefficients must be one row or one column, got {d.shape}")
    coeffs = d.ravel()
    if len(coeffs) not in DISTORTION_MODELS[model]:
        raise ConfigError(
            f"{where}: distortion_coefficients: {model} takes "
            f"{' or '.join(map(str, DISTORTION_MODELS[model]))} coefficients, got {len(coeffs)}"
        )
    if "rectification_matrix" in data:
        _matrix(data["rectification_matrix"], f"{where}: rectification_matrix", (3, 3))
    if "projection_matrix" in data:
        _matrix(data["projection_matrix"], f"{where}: projection_matrix", (3, 4))
    return CameraModel(
        name=name,
        width_px=width,
        height_px=height,
        matrix=tuple(float(x) for x in k.ravel()),
        distortion_model=model,
        distortion=tuple(float(x) for x in coeffs),
    )


def load_camera(path: str | Path) -> CameraModel:
    """Read and validate a ROS camera-calibration YAML file."""
    return camera_from_mapping(load_yaml(path), str(path))


def camera_from_camera_info(
    width: int,
    height: int,
    distortion_model: str,
    d: Sequence[float],
    k: Sequence[float],
    name: str = "camera_info",
    where: str = "camera_info",
    binning: tuple[int, int] = (0, 0),
    roi: tuple[int, int, int, int] = (0, 0, 0, 0),
) -> CameraModel:
    """Intrinsics from the fields of a ``sensor_msgs/CameraInfo``.

    Parameters
    ----------
    width, height : int
        ``width``, ``height`` of the message, px.
    distortion_model : str
        ``plumb_bob`` or ``rational_polynomial`` (empty with an empty ``d``: no distortion).
    d : sequence of float
        Distortion coefficients (empty: none).
    k : sequence of 9 floats
        Row-major camera matrix.
    name : str
        Camera name (the message's ``header.frame_id``).
    where : str
        Names the message in errors (``camera_info on /camera/camera_info``).
    binning : (binning_x, binning_y)
        Only 0 or 1 (no binning) is supported.
    roi : (x_offset, y_offset, height, width)
        Only the full image (all zero, or the whole frame) is supported.

    Raises
    ------
    ConfigError
        An uncalibrated camera (``k`` all zero, as drivers without a calibration publish), binning or a
        region of interest, or anything :func:`camera_from_mapping` rejects.
    """
    kk = [float(x) for x in k]
    if len(kk) != 9:
        raise ConfigError(f"{where}: K must hold 9 numbers, got {len(kk)}")
    if all(x == 0.0 for x in kk):
        raise ConfigError(
            f"{where}: K is all zero, i.e. the camera driver has no calibration; calibrate the camera "
            "(overhead-calibrate-intrinsics) and give the driver its file, or set camera_file"
        )
    if max(binning) > 1:
        raise ConfigError(
            f"{where}: binning {binning[0]}x{binning[1]} is not supported (use full resolution)"
        )
    x0, y0, rh, rw = roi
    if (rh or rw or x0 or y0) and (x0, y0, rh, rw) != (0, 0, height, width):
        raise ConfigError(f"{where}: a region of interest {roi} is not supported (use the full image)")
    dd = [float(x) for x in d]
    model = distortion_model or "plumb_bob"
    if not dd and model in ("plumb_bob", "rational_polynomial"):
        dd = [0.0] * (5 if model == "plumb_bob" else 8)
    mapping = {
        "image_width": int(width),
        "image_height": int(height),
        "camera_name": name or "camera_info",
        "camera_matrix": {"rows": 3, "cols": 3, "data": kk},
        "distortion_model": model,
        "distortion_coefficients": {"rows": 1, "cols": len(dd), "data": dd},
    }
    return camera_from_mapping(mapping, where)


def camera_yaml(camera: CameraModel, header: str = "", projection_matrix: ArrayLike | None = None) -> str:
    """The ROS camera-calibration YAML of ``camera``.

    Parameters
    ----------
    camera : CameraModel
    header : str
        Comment lines put first (each is prefixed with ``# `` unless it already starts with ``#``).
    projection_matrix : array_like, shape (3, 3) or (3, 4), optional
        ``P`` of the rectified image (default: ``[K | 0]``); ROS's calibrator writes
        ``cv2.getOptimalNewCameraMatrix(K, D, size, alpha=0)``.
    """
    m = camera.to_mapping()
    if projection_matrix is not None:
        p = np.asarray(projection_matrix, dtype=np.float64)
        if p.shape == (3, 3):
            p = np.hstack([p, np.zeros((3, 1))])
        if p.shape != (3, 4):
            raise ConfigError(f"projection_matrix must be 3x3 or 3x4, got shape {p.shape}")
        m["projection_matrix"] = {"rows": 3, "cols": 4, "data": [float(x) for x in p.ravel()]}
    lines = [ln if ln.startswith("#") else f"# {ln}" for ln in header.splitlines()]
    body = yaml.safe_dump(m, sort_keys=False, default_flow_style=None, width=200)
    return "\n".join(lines) + ("\n" if lines else "") + body


def save_camera(
    path: str | Path, camera: CameraModel, header: str = "", projection_matrix: ArrayLike | None = None
) -> None:
    """Write ``camera`` as a ROS camera-calibration YAML file (see :func:`camera_yaml`).

    Raises
    ------
    ConfigError
        If the file cannot be written (the message names it and the reason).
    """
    text = camera_yaml(camera, header, projection_matrix)
    write_text(path, text)


def rotation_looking_down(
    yaw_rad: float = 0.0, tilt_x_rad: float = 0.0, tilt_y_rad: float = 0.0
) -> NDArray[np.float64]:
    """World-to-camera rotation of a camera looking straight down, then tilted.

    With no yaw or tilt the image shows the floor as a map: world x to the right, world y up
    (``x_c = x_w``, ``y_c = -y_w``, ``z_c = -z_w``).

    Parameters
    ----------
    yaw_rad : float
        Rotation of the camera about the world z axis, rad.
    tilt_x_rad, tilt_y_rad : float
        Tilt of the optical axis about the world x and y axes, rad.

    Returns
    -------
    ndarray, shape (3, 3)
    """
    down = np.diag([1.0, -1.0, -1.0])
    cz, sz = math.cos(yaw_rad), math.sin(yaw_rad)
    cx, sx = math.cos(tilt_x_rad), math.sin(tilt_x_rad)
    cy, sy = math.cos(tilt_y_rad), math.sin(tilt_y_rad)
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    cam_to_world = rz @ ry @ rx @ down.T
    return np.asarray(cam_to_world.T)


@dataclass(frozen=True)
class CameraPose:
    """World-to-camera transform ``X_c = R X_w + t`` (immutable).

    Attributes
    ----------
    rvec : tuple of 3 floats
        ``R`` as a Rodrigues vector, rad.
    tvec : tuple of 3 floats
        ``t``, the world origin in the camera frame, m.
    """

    rvec: tuple[float, float, float]
    tvec: tuple[float, float, float]

    @classmethod
    def from_rt(cls, rotation: ArrayLike, translation: ArrayLike) -> CameraPose:
        """From a rotation matrix (3, 3) and a translation (3,), m."""
        r = np.asarray(rotation, dtype=np.float64).reshape(3, 3)
        rv, _ = cv2.Rodrigues(r)
        t = np.asarray(translation, dtype=np.float64).reshape(3)
        return cls(
            (float(rv[0, 0]), float(rv[1, 0]), float(rv[2, 0])), (float(t[0]), float(t[1]), float(t[2]))
        )

    @classmethod
    def looking_down(
        cls,
        center_world: ArrayLike,
        yaw_rad: float = 0.0,
        tilt_x_rad: float = 0.0,
        tilt_y_rad: float = 0.0,
    ) -> CameraPose:
        """A camera at ``center_world`` (m) looking down (see :func:`rotation_looking_down`)."""
        r = rotation_looking_down(yaw_rad, tilt_x_rad, tilt_y_rad)
        c = np.asarray(center_world, dtype=np.float64).reshape(3)
        return cls.from_rt(r, -r @ c)

    @property
    def rotation(self) -> NDArray[np.float64]:
        """``R``, shape (3, 3)."""
        r, _ = cv2.Rodrigues(np.asarray(self.rvec, dtype=np.float64))
        return np.asarray(r, dtype=np.float64)

    @property
    def translation(self) -> NDArray[np.float64]:
        """``t``, shape (3,), m."""
        return np.asarray(self.tvec, dtype=np.float64)

    @property
    def center_world(self) -> NDArray[np.float64]:
        """Camera centre in the world, shape (3,), m: ``-R^T t``."""
        return np.asarray(-self.rotation.T @ self.translation)


def intersect_rays_with_plane(
    pose: CameraPose, normalized: ArrayLike, height_m: float | ArrayLike
) -> NDArray[np.float64]:
    """World points where viewing rays meet the horizontal plane ``z = height_m``.

    Parameters
    ----------
    pose : CameraPose
    normalized : array_like, shape (N, 2)
        Undistorted normalised image coordinates (see :meth:`CameraModel.undistort`).
    height_m : float or array_like of shape (N,), m
        Height of the plane above the floor (one per ray or shared).

    Returns
    -------
    ndarray, shape (N, 3), m

    Raises
    ------
    GeometryError
        If a ray is parallel to the plane or meets it behind the camera.
    """
    xy = np.asarray(normalized, dtype=np.float64).reshape(-1, 2)
    r = pose.rotation
    c = pose.center_world
    d_cam = np.column_stack([xy, np.ones(len(xy))])
    d_world = d_cam @ r  # rows: R^T d
    h = np.broadcast_to(np.asarray(height_m, dtype=np.float64), (len(xy),))
    dz = d_world[:, 2]
    if np.any(np.abs(dz) < 1e-12):
        raise GeometryError("a viewing ray is parallel to the marker plane")
    s = (h - c[2]) / dz
    if np.any(s <= 0):
        raise GeometryError(f"a viewing ray meets the plane z = {h.max():.3f} m behind the camera")
    return np.asarray(c + s[:, None] * d_world)
