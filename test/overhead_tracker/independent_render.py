"""Frames made without the tracker's camera code: inverse mapping through ``cv2.projectPoints``.

The tracker projects with :class:`overhead_tracker.camera.CameraModel` and undistorts with
``cv2.undistortPoints``; its renderer warps marker bitmaps by homographies through the same model.
This renderer shares none of that. It is an *inverse mapping*: every (supersampled) output pixel gets
its viewing ray by numerically inverting ``cv2.projectPoints`` (Newton's method with a
finite-difference Jacobian, on a coarse grid of pixels, interpolated by bicubic splines and checked by
projecting a random sample of the interpolated rays forward again: :attr:`RayMap.max_residual_px`).
Each textured plane (a ChArUco board, a marker with its white quiet zone, the floor) is intersected
with the rays of the pixels around its projection, and its texture sampled where the rays land. The
supersampled image is area-averaged to the output size, slightly blurred and given sensor noise.

A plain test helper (imported by name, see conftest.py); no test of this module's own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import RectBivariateSpline

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]


def _project_normalized(xy: F64, k: F64, dist: F64) -> F64:
    """Distorted pixels of normalised camera-frame directions (x, y, 1), by cv2.projectPoints."""
    pts = np.column_stack([xy, np.ones(len(xy))])
    uv, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), k, dist)
    return np.asarray(uv, dtype=np.float64).reshape(-1, 2)


def invert_projection(uv: F64, k: F64, dist: F64, iterations: int = 12) -> F64:
    """Normalised undistorted coordinates whose projection is ``uv`` (Newton on cv2.projectPoints)."""
    xy = np.column_stack([(uv[:, 0] - k[0, 2]) / k[0, 0], (uv[:, 1] - k[1, 2]) / k[1, 1]])
    h = 1e-7
    for _ in range(iterations):
        p = _project_normalized(xy, k, dist)
        px = _project_normalized(xy + np.array([h, 0.0]), k, dist)
        py = _project_normalized(xy + np.array([0.0, h]), k, dist)
        j11, j21 = (px[:, 0] - p[:, 0]) / h, (px[:, 1] - p[:, 1]) / h
        j12, j22 = (py[:, 0] - p[:, 0]) / h, (py[:, 1] - p[:, 1]) / h
        r0, r1 = uv[:, 0] - p[:, 0], uv[:, 1] - p[:, 1]
        det = j11 * j22 - j12 * j21
        xy = xy + np.column_stack([(j22 * r0 - j12 * r1) / det, (-j21 * r0 + j11 * r1) / det])
    return xy


class RayMap:
    """Viewing ray of every supersampled pixel of one camera.

    Parameters
    ----------
    k : ndarray (3, 3)
    dist : ndarray (n,)
        OpenCV distortion coefficients.
    width, height : int
        Output image size, px.
    supersample : int
        Sub-pixels per pixel and side.
    grid_step : int
        Spacing of the exactly inverted pixels, in sub-pixels (bicubic in between).
    """

    def __init__(
        self, k: F64, dist: F64, width: int, height: int, supersample: int = 2, grid_step: int = 8
    ) -> None:
        self.k = np.asarray(k, dtype=np.float64)
        self.dist = np.asarray(dist, dtype=np.float64).ravel()
        self.width, self.height, self.ss = width, height, supersample
        ss = supersample
        fw, fh = width * ss, height * ss
        pad = 3
        gx = (np.arange(-pad, fw // grid_step + pad + 2) * grid_step).astype(np.float64)
        gy = (np.arange(-pad, fh // grid_step + pad + 2) * grid_step).astype(np.float64)
        # sub-pixel index i has its centre at output pixel coordinate (i + 0.5) / ss - 0.5
        u = (gx + 0.5) / ss - 0.5
        v = (gy + 0.5) / ss - 0.5
        uu, vv = np.meshgrid(u, v)
        xy = invert_projection(np.column_stack([uu.ravel(), vv.ravel()]), self.k, self.dist)
        # bicubic splines through the exact inversions, evaluated on the sub-pixel grid (separable)
        fx_idx = np.arange(fw, dtype=np.float64)
        fy_idx = np.arange(fh, dtype=np.float64)
        sx = RectBivariateSpline(gy, gx, xy[:, 0].reshape(uu.shape), kx=3, ky=3)
        sy = RectBivariateSpline(gy, gx, xy[:, 1].reshape(uu.shape), kx=3, ky=3)
        self.x: F32 = np.asarray(sx(fy_idx, fx_idx), dtype=np.float32)
        self.y: F32 = np.asarray(sy(fy_idx, fx_idx), dtype=np.float32)
        # check: interpolated rays projected forward land on their sub-pixel centres
        rng = np.random.default_rng(0)
        ii = rng.integers(0, fw, 20000)
        jj = rng.integers(0, fh, 20000)
        back = _project_normalized(
            np.column_stack([self.x[jj, ii], self.y[jj, ii]]).astype(np.float64), self.k, self.dist
        )
        want = np.column_stack([(ii + 0.5) / ss - 0.5, (jj + 0.5) / ss - 0.5])
        self.max_residual_px = float(np.abs(back - want).max())


@dataclass(frozen=True)
class Patch:
    """A textured plane in the camera frame.

    The texture's texel ``(col, row)`` has its centre at ``top_left + (col + 0.5) * right + (row + 0.5)
    * down`` (camera frame, m); ``right`` and ``down`` are one texel long and perpendicular.
    """

    texture: F32
    top_left: F64
    right: F64
    down: F64


def world_patch(
    texture: F32,
    r_wc: F64,
    t_wc: F64,
    center_xy: tuple[float, float],
    height_m: float,
    theta_rad: float,
    side_m: float,
) -> Patch:
    """A square texture lying flat at ``height_m``, its top edge (as printed) towards the local +y axis.

    ``theta_rad`` turns its left-to-right direction from world x (the tracker's marker convention).
    """
    n = texture.shape[1]
    ex = np.array([math.cos(theta_rad), math.sin(theta_rad), 0.0])
    ey = np.array([-math.sin(theta_rad), math.cos(theta_rad), 0.0])
    c = np.array([center_xy[0], center_xy[1], height_m])
    tl_w = c - 0.5 * side_m * ex + 0.5 * side_m * ey
    return Patch(texture, r_wc @ tl_w + t_wc, r_wc @ (ex * side_m / n), r_wc @ (-ey * side_m / n))


class PlaneRenderer:
    """Renders textured planes through a :class:`RayMap` (inverse mapping)."""

    def __init__(self, rays: RayMap) -> None:
        self.rays = rays
        self._mips: dict[tuple[int, int], F32] = {}

    def _bbox(self, p: Patch) -> tuple[int, int, int, int] | None:
        h, w = p.texture.shape
        s = np.linspace(0.0, 1.0, 33)
        edges = [(s * w, 0 * s), (0 * s + w, s * h), (s * w, 0 * s + h), (0 * s, s * h)]
        pts = np.vstack([p.top_left + np.outer(a, p.right) + np.outer(b, p.down) for a, b in edges]).astype(
            np.float64
        )
        if np.any(pts[:, 2] <= 1e-3):
            return None
        uv, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), self.rays.k, self.rays.dist)
        uv = uv.reshape(-1, 2)
        ss = self.rays.ss
        fw, fh = self.rays.width * ss, self.rays.height * ss
        x0 = max(0, math.floor((uv[:, 0].min() + 0.5) * ss) - 4)
        y0 = max(0, math.floor((uv[:, 1].min() + 0.5) * ss) - 4)
        x1 = min(fw, math.ceil((uv[:, 0].max() + 0.5) * ss) + 4)
        y1 = min(fh, math.ceil((uv[:, 1].max() + 0.5) * ss) + 4)
        if x1 <= x0 or y1 <= y0:
            return None
        return x0, y0, x1, y1

    def _level(self, p: Patch, box: tuple[int, int, int, int]) -> tuple[F32, float]:
        """A mip level of the texture with about one texel per sub-pixel or more (no aliasing)."""
        h, w = p.texture.shape
        x0, y0, x1, y1 = box
        texels = math.hypot(w, h)
        subpx = math.hypot(x1 - x0, y1 - y0)
        level = max(0, math.floor(math.log2(max(texels / max(subpx, 1.0), 1.0))))
        key = (id(p.texture), level)
        if key not in self._mips:
            f = 2**level
            self._mips[key] = np.asarray(
                cv2.resize(p.texture, (max(1, w // f), max(1, h // f)), interpolation=cv2.INTER_AREA)
                if level
                else p.texture,
                dtype=np.float32,
            )
        tex = self._mips[key]
        return tex, w / tex.shape[1]

    def draw(self, img: F32, p: Patch) -> bool:
        """Composite ``p`` into the supersampled float image ``img`` (in place); False if out of view."""
        box = self._bbox(p)
        if box is None:
            return False
        x0, y0, x1, y1 = box
        texture, scale = self._level(p, box)
        dx = self.rays.x[y0:y1, x0:x1].astype(np.float64)
        dy = self.rays.y[y0:y1, x0:x1].astype(np.float64)
        r, d, o = p.right, p.down, p.top_left
        nrm = np.cross(r, d)
        denom = nrm[0] * dx + nrm[1] * dy + nrm[2]
        s = float(nrm @ o) / np.where(np.abs(denom) < 1e-12, np.nan, denom)
        qx, qy, qz = s * dx - o[0], s * dy - o[1], s - o[2]
        col = (qx * r[0] + qy * r[1] + qz * r[2]) / float(r @ r) / scale - 0.5
        row = (qx * d[0] + qy * d[1] + qz * d[2]) / float(d @ d) / scale - 0.5
        behind = ~(s > 0)
        col[behind] = -1e6
        row[behind] = -1e6
        mx, my = col.astype(np.float32), row.astype(np.float32)
        tex = cv2.remap(texture, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=(0.0,))
        ones = np.ones_like(texture)
        alpha = cv2.remap(ones, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=(0.0,))
        roi = img[y0:y1, x0:x1]
        roi *= 1.0 - alpha
        roi += tex
        return True

    def finish(
        self, img: F32, rng: np.random.Generator, blur_px: float = 0.5, noise_dn: float = 1.5
    ) -> NDArray[np.uint8]:
        """Area-average to the output size, blur (optics, px), add Gaussian noise (DN), round to uint8."""
        out = cv2.resize(img, (self.rays.width, self.rays.height), interpolation=cv2.INTER_AREA)
        if blur_px > 0:
            out = cv2.GaussianBlur(out, (0, 0), blur_px)
        if noise_dn > 0:
            out = out + rng.normal(0.0, noise_dn, out.shape).astype(np.float32)
        return np.clip(out + 0.5, 0, 255).astype(np.uint8)

    def blank(self, gray: float) -> F32:
        return np.full((self.rays.height * self.rays.ss, self.rays.width * self.rays.ss), gray, np.float32)


# -- ChArUco views ------------------------------------------------------------------------------------


def charuco_texture(
    board: object, squares: tuple[int, int], square_m: float, px_per_m: float, margin_squares: float
) -> tuple[F32, float]:
    """The board as printed with a white margin; returns (texture DN, margin in m)."""
    sq_px = round(square_m * px_per_m)
    margin_px = round(margin_squares * sq_px)
    w = squares[0] * sq_px + 2 * margin_px
    h = squares[1] * sq_px + 2 * margin_px
    img = board.generateImage((w, h), marginSize=margin_px, borderBits=1)  # type: ignore[attr-defined]
    tex = (20.0 + (230.0 - 20.0) * (img.astype(np.float32) / 255.0)).astype(np.float32)
    return tex, margin_px / (sq_px / square_m)


def board_patch(tex: F32, texel_m: float, margin_m: float, r_b: F64, t_b: F64) -> Patch:
    """A board texture whose board frame (x right, y down, origin at the first square's outer corner)
    is at ``X_cam = r_b X_board + t_b``."""
    return Patch(
        tex, r_b @ np.array([-margin_m, -margin_m, 0.0]) + t_b, r_b[:, 0] * texel_m, r_b[:, 1] * texel_m
    )


def rotation_xyz(rx: float, ry: float, rz: float) -> F64:
    cx, sx, cy, sy, cz, sz = (
        math.cos(rx),
        math.sin(rx),
        math.cos(ry),
        math.sin(ry),
        math.cos(rz),
        math.sin(rz),
    )
    mx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    my = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    mz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return np.asarray(mx @ my @ mz)


def view_poses(
    rays: RayMap, board_size_m: tuple[float, float], n_views: int, rng: np.random.Generator
) -> list[tuple[F64, F64]]:
    """Board poses spread over the image (its corners first), 0.45-0.8 m away, tilted up to 40 deg."""
    w, h = rays.width, rays.height
    targets = [(0.12, 0.14), (0.88, 0.14), (0.88, 0.86), (0.12, 0.86)] * 2
    targets += [(0.5, 0.5), (0.3, 0.5), (0.7, 0.5), (0.5, 0.2), (0.5, 0.8)]
    while len(targets) < n_views:
        targets.append((float(rng.uniform(0.1, 0.9)), float(rng.uniform(0.12, 0.88))))
    out = []
    for k, (fx, fy) in enumerate(targets[:n_views]):
        uv = np.array([[fx * w, fy * h]])
        ray = invert_projection(uv, rays.k, rays.dist)[0]
        dist_m = float(rng.uniform(0.45, 0.8))
        tilt = math.radians(float(rng.uniform(15.0, 30.0 if k < 8 else 40.0)))
        az = float(rng.uniform(-math.pi, math.pi)) if k >= 8 else math.atan2(fy - 0.5, fx - 0.5)
        rx, ry = tilt * math.sin(az), -tilt * math.cos(az)
        r_b = rotation_xyz(rx, ry, float(rng.uniform(-0.4, 0.4)))
        centre = np.array([0.5 * board_size_m[0], 0.5 * board_size_m[1], 0.0])
        target = np.array([ray[0], ray[1], 1.0]) * dist_m / math.sqrt(1 + ray[0] ** 2 + ray[1] ** 2)
        out.append((r_b, target - r_b @ centre))
    return out


# -- overhead frames ----------------------------------------------------------------------------------


def marker_texture(dictionary: object, marker_id: int, cells: int, px_per_cell: int) -> F32:
    """An ArUco marker with a white quiet zone of one cell, DN; ``cells`` counts the black border too."""
    raw = cv2.aruco.generateImageMarker(dictionary, marker_id, cells * px_per_cell)
    img = cv2.copyMakeBorder(
        raw, px_per_cell, px_per_cell, px_per_cell, px_per_cell, cv2.BORDER_CONSTANT, value=(255,)
    )
    return (25.0 + (230.0 - 25.0) * (img.astype(np.float32) / 255.0)).astype(np.float32)
