"""Synthetic overhead-camera images of the floor markers and the robots' markers (pure: no ROS).

Every marker is drawn as its printed bitmap (``cv2.aruco.generateImageMarker``, with a white quiet zone
around it) warped by the homography that maps the bitmap's corners onto the marker's projected
corners, through the same pinhole + distortion model the tracker inverts (:class:`CameraModel`).
Robot markers lie at their height, rotated by the robot heading. Patches are rendered supersampled
and area-averaged, so edges are anti-aliased and corners sit where the projection puts them.
The floor is a grey texture with the arena's boundary tape; floor markers are drawn once.

Entry points
------------
:class:`SceneRenderer`
    ``render(robot_states, effects)`` gives a uint8 grey frame (H, W).
:class:`RobotState`
    Pose and (optional) velocity of one robot; the velocity smears its marker over the exposure.
:class:`MarkerPlacement`
    An extra marker anywhere (duplicated ids, distractors, floor markers moved in tests).
:func:`linear_blur_kernel`
    The kernel of a straight motion blur of a given length and direction.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from .camera import CameraModel, CameraPose
from .config import ArenaConfig, RobotsConfig, marker_corners_local
from .geometry import pose_to_marker_corners
from .settings import ImageEffects, RenderSettings


@dataclass(frozen=True)
class RobotState:
    """Pose and velocity of one robot at the capture time.

    Attributes
    ----------
    x_m, y_m : float
        Marker centre, world frame, m.
    theta_rad : float
        Heading (the marker's x axis), rad.
    vx_mps, vy_mps : float
        Velocity, m/s (only for motion blur).
    omega_radps : float
        Turn rate, rad/s (only for motion blur).
    """

    x_m: float
    y_m: float
    theta_rad: float
    vx_mps: float = 0.0
    vy_mps: float = 0.0
    omega_radps: float = 0.0


@dataclass(frozen=True)
class MarkerPlacement:
    """A marker lying flat anywhere: id, centre (m), heading (rad), side (m), height above the floor (m)."""

    marker_id: int
    x_m: float
    y_m: float
    theta_rad: float
    size_m: float
    height_m: float


def linear_blur_kernel(length_px: float, angle_rad: float) -> NDArray[np.float32]:
    """Normalised kernel of a straight blur of ``length_px`` along ``angle_rad`` (image x right, y down).

    Returns
    -------
    ndarray, shape (k, k), float32, sums to 1
        Centred, so the blur does not shift the image.
    """
    half = math.ceil(length_px / 2.0) + 1
    k = np.zeros((2 * half + 1, 2 * half + 1), dtype=np.float32)
    n = max(2, math.ceil(length_px * 8))
    for t in np.linspace(-length_px / 2.0, length_px / 2.0, n):
        x = half + t * math.cos(angle_rad)
        y = half + t * math.sin(angle_rad)
        x0, y0 = math.floor(x), math.floor(y)
        fx, fy = x - x0, y - y0
        k[y0, x0] += (1 - fx) * (1 - fy)
        k[y0, x0 + 1] += fx * (1 - fy)
        k[y0 + 1, x0] += (1 - fx) * fy
        k[y0 + 1, x0 + 1] += fx * fy
    return np.asarray(k / k.sum(), dtype=np.float32)


class SceneRenderer:
    """Renders overhead frames of one arena and robot layout through one camera.

    Parameters
    ----------
    camera : CameraModel
    pose : CameraPose
        Where the camera is over the floor.
    arena : ArenaConfig
        Floor markers (drawn once, into the background) and the extent (boundary tape).
    robots : RobotsConfig
        Marker id, size and height of every robot that may be rendered.
    settings : RenderSettings
    seed : int or None
        Seed of the floor texture and of every per-frame random draw (noise, jitter, blur direction).
    """

    def __init__(
        self,
        camera: CameraModel,
        pose: CameraPose,
        arena: ArenaConfig,
        robots: RobotsConfig,
        settings: RenderSettings | None = None,
        seed: int | None = 0,
    ) -> None:
        self.camera = camera
        self.pose = pose
        self.arena = arena
        self.robots = robots
        self.settings = settings or RenderSettings()
        self.rng = np.random.default_rng(seed)
        self._dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, arena.dictionary))
        self._bitmaps: dict[int, NDArray[np.float32]] = {}
        self._gradient: tuple[float, float, NDArray[np.float32]] | None = None
        self._noise_bank: NDArray[np.float32] | None = None
        self._background = self._render_background()

    # -- static parts ---------------------------------------------------------------------------------

    @property
    def background(self) -> NDArray[np.float32]:
        """The floor with its markers, float32 DN, shape (H, W) (a copy)."""
        return self._background.copy()

    def _render_background(self) -> NDArray[np.float32]:
        s = self.settings
        h, w = self.camera.height_px, self.camera.width_px
        img = np.full((h, w), s.floor_gray, dtype=np.float32)
        if s.floor_texture_dn > 0:
            tex = self.rng.standard_normal((h, w), dtype=np.float32)
            tex = np.asarray(cv2.GaussianBlur(tex, (0, 0), s.floor_texture_scale_px), dtype=np.float32)
            std = float(tex.std())
            if std > 0:
                img += tex * np.float32(s.floor_texture_dn / std)
        if self.arena.extent_m is not None and s.outline_width_m > 0:
            self._draw_outline(img)
        for m in self.arena.floor_markers:
            self.draw_marker(img, m.marker_id, [pose_to_marker_corners(*m.center_m, 0.0, m.size_m, 0.0)])
        return img

    def _draw_outline(self, img: NDArray[np.float32]) -> None:
        assert self.arena.extent_m is not None
        (x0, x1), (y0, y1) = self.arena.extent_m
        wd = self.settings.outline_width_m
        shift = 4
        contours = []
        for dx in (0.0, wd):
            pts = _densify(
                [(x0 + dx, y0 + dx), (x1 - dx, y0 + dx), (x1 - dx, y1 - dx), (x0 + dx, y1 - dx)], 0.05
            )
            if not self._in_view(np.column_stack([pts, np.zeros(len(pts))]), any_point=True):
                continue
            uv = self.camera.project(self.pose, np.column_stack([pts, np.zeros(len(pts))]))
            contours.append(np.round(uv * (1 << shift)).astype(np.int32))
        if len(contours) == 2:
            cv2.fillPoly(img, contours, (float(self.settings.outline_gray),), cv2.LINE_AA, shift)

    def _bitmap(self, marker_id: int) -> NDArray[np.float32]:
        """Printed marker with its white quiet zone, float32 DN, square."""
        if marker_id not in self._bitmaps:
            s = self.settings
            cells = self._dictionary.markerSize + 2
            cell = s.bitmap_cell_px
            raw = cv2.aruco.generateImageMarker(self._dictionary, marker_id, cells * cell)
            pad = round(s.plate_margin_cells * cell)
            img = cv2.copyMakeBorder(raw, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=(255,))
            self._bitmaps[marker_id] = (
                s.ink_dn + (s.paper_dn - s.ink_dn) * (img.astype(np.float32) / 255.0)
            ).astype(np.float32)
        return self._bitmaps[marker_id]

    def _plate_factor(self) -> float:
        cells = self._dictionary.markerSize + 2
        return (
            cells
            + 2
            * round(self.settings.plate_margin_cells * self.settings.bitmap_cell_px)
            / self.settings.bitmap_cell_px
        ) / cells

    def _in_view(self, points_world: NDArray[np.float64], any_point: bool = False) -> bool:
        """Whether points are in front of the camera and (all / any) near the frame, undistorted."""
        r, t = self.pose.rotation, self.pose.translation
        pc = points_world @ r.T + t
        if np.any(pc[:, 2] <= 1e-6):
            return False
        k = self.camera.K
        fov = self.settings.fov_margin
        u = k[0, 0] * pc[:, 0] / pc[:, 2] + k[0, 2]
        v = k[1, 1] * pc[:, 1] / pc[:, 2] + k[1, 2]
        w, h = self.camera.width_px, self.camera.height_px
        ok = (u > -fov * w) & (u < (1 + fov) * w) & (v > -fov * h) & (v < (1 + fov) * h)
        return bool(ok.any() if any_point else ok.all())

    # -- markers --------------------------------------------------------------------------------------

    def draw_marker(
        self, img: NDArray[np.float32], marker_id: int, corner_samples: list[NDArray[np.float64]]
    ) -> bool:
        """Composite one marker (with its quiet zone) into ``img``, averaged over motion samples.

        Parameters
        ----------
        img : ndarray, shape (H, W), float32 DN
            Modified in place.
        marker_id : int
        corner_samples : list of ndarray, shape (4, 3), m
            World corners of the black square (ArUco order) at each sub-exposure instant.

        Returns
        -------
        bool
            False if the marker is outside the view (nothing drawn).
        """
        f = self._plate_factor()
        plates_px = []
        for corners in corner_samples:
            centre = corners.mean(axis=0)
            plate = centre + (corners - centre) * f
            if not self._in_view(plate):
                return False
            plates_px.append(self.camera.project(self.pose, plate))
        allpx = np.vstack(plates_px)
        h, w = img.shape
        x0 = max(0, math.floor(allpx[:, 0].min()) - 1)
        y0 = max(0, math.floor(allpx[:, 1].min()) - 1)
        x1 = min(w, math.ceil(allpx[:, 0].max()) + 2)
        y1 = min(h, math.ceil(allpx[:, 1].max()) + 2)
        if x1 <= x0 or y1 <= y0:
            return False
        ss = self.settings.supersample
        bitmap = self._bitmap(marker_id)
        n = bitmap.shape[0]
        src = np.array([[-0.5, -0.5], [n - 0.5, -0.5], [n - 0.5, n - 0.5], [-0.5, n - 0.5]], dtype=np.float32)
        ones = np.ones_like(bitmap)
        pw, ph = (x1 - x0) * ss, (y1 - y0) * ss
        acc = np.zeros((ph, pw), dtype=np.float32)
        cov = np.zeros((ph, pw), dtype=np.float32)
        for px in plates_px:
            # Low-res coordinate u maps to supersampled (u - x0 + 0.5) * ss - 0.5 (pixel centres).
            dst = ((px - [x0, y0]) + 0.5) * ss - 0.5
            hmg = cv2.getPerspectiveTransform(src, dst.astype(np.float32))
            acc += cv2.warpPerspective(bitmap, hmg, (pw, ph), flags=cv2.INTER_LINEAR, borderValue=(0.0,))
            cov += cv2.warpPerspective(ones, hmg, (pw, ph), flags=cv2.INTER_LINEAR, borderValue=(0.0,))
        k = float(len(plates_px))
        if ss > 1:
            acc = cv2.resize(acc, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
            cov = cv2.resize(cov, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
        acc /= k
        cov = np.clip(cov / k, 0.0, 1.0)
        roi = img[y0:y1, x0:x1]
        roi *= 1.0 - cov
        roi += acc
        return True

    def robot_marker_samples(
        self, robot_id: str, state: RobotState, exposure_s: float
    ) -> list[NDArray[np.float64]]:
        """World corners of a robot's marker at each sub-exposure instant, centred on the capture time."""
        r = self.robots.robot(robot_id)
        moving = exposure_s > 0 and (state.vx_mps, state.vy_mps, state.omega_radps) != (0.0, 0.0, 0.0)
        times = (
            np.linspace(-0.5 * exposure_s, 0.5 * exposure_s, self.settings.motion_samples)
            if moving
            else np.zeros(1)
        )
        return [
            pose_to_marker_corners(
                state.x_m + state.vx_mps * t,
                state.y_m + state.vy_mps * t,
                state.theta_rad + state.omega_radps * t,
                r.marker_size_m,
                r.marker_height_m,
            )
            for t in times
        ]

    # -- frames ---------------------------------------------------------------------------------------

    def render(
        self,
        robots: Mapping[str, RobotState | tuple[float, float, float]],
        effects: ImageEffects | None = None,
        extra_markers: Iterable[MarkerPlacement] = (),
    ) -> NDArray[np.uint8]:
        """One frame with the given robots (others are not drawn) and effects.

        Parameters
        ----------
        robots : mapping robot id -> RobotState or (x_m, y_m, theta_rad)
            Ids must be in the renderer's :class:`RobotsConfig` (KeyError otherwise).
        effects : ImageEffects
        extra_markers : iterable of MarkerPlacement
            Drawn after the robots, e.g. a second marker with a robot's id.

        Returns
        -------
        ndarray, shape (H, W), uint8
        """
        effects = effects or ImageEffects()
        img = self._background.copy()
        states = {k: v if isinstance(v, RobotState) else RobotState(*v) for k, v in robots.items()}
        # Lower markers first, so a higher one occludes it.
        for rid in sorted(states, key=lambda i: self.robots.robot(i).marker_height_m):
            r = self.robots.robot(rid)
            self.draw_marker(
                img, r.marker_id, self.robot_marker_samples(rid, states[rid], effects.exposure_s)
            )
        for m in extra_markers:
            self.draw_marker(
                img, m.marker_id, [pose_to_marker_corners(m.x_m, m.y_m, m.theta_rad, m.size_m, m.height_m)]
            )
        return self.apply_effects(img, effects)

    def apply_effects(self, img: NDArray[np.float32], effects: ImageEffects) -> NDArray[np.uint8]:
        """Blur, lighting and noise (see :class:`ImageEffects`), then rounding to uint8. Modifies ``img``."""
        e = effects
        if e.motion_blur_px > 0:
            angle = e.motion_blur_angle_rad
            if angle is None:
                angle = float(self.rng.uniform(0.0, math.pi))
            kernel = linear_blur_kernel(e.motion_blur_px, angle)
            img = np.asarray(cv2.filter2D(img, -1, kernel, borderType=cv2.BORDER_REFLECT), dtype=np.float32)
        gain = e.gain * (
            1.0 + (self.rng.uniform(-e.gain_jitter, e.gain_jitter) if e.gain_jitter > 0 else 0.0)
        )
        offset = e.offset_dn + (
            self.rng.uniform(-e.offset_jitter_dn, e.offset_jitter_dn) if e.offset_jitter_dn > 0 else 0.0
        )
        if e.gradient_x != 0.0 or e.gradient_y != 0.0:
            img *= self._gradient_map(e.gradient_x, e.gradient_y) * np.float32(gain)
        elif gain != 1.0:
            img *= np.float32(gain)
        if offset != 0.0:
            img += np.float32(offset)
        if e.noise_sigma_dn > 0:
            img += self._noise(img.shape) * np.float32(e.noise_sigma_dn)
        img += np.float32(0.5)
        np.clip(img, 0.0, 255.0, out=img)
        return np.asarray(img.astype(np.uint8))

    def _noise(self, shape: tuple[int, ...]) -> NDArray[np.float32]:
        """Unit Gaussian noise of ``shape``: a window at a random offset into one of a few stored fields.

        Drawing 2 million normals costs ~20 ms a frame; the stored fields (drawn once from the seeded
        generator) give 2 x 65 x 65 different noise frames for the cost of an addition.
        """
        h, w = shape[0], shape[1]
        pad = self.settings.noise_pad_px
        fields = self.settings.noise_fields
        if self._noise_bank is None or self._noise_bank.shape != (fields, h + pad, w + pad):
            self._noise_bank = self.rng.standard_normal((fields, h + pad, w + pad), dtype=np.float32)
        k = int(self.rng.integers(fields))
        dy, dx = (int(v) for v in self.rng.integers(0, pad + 1, 2))
        return self._noise_bank[k, dy : dy + h, dx : dx + w]

    def _gradient_map(self, gx: float, gy: float) -> NDArray[np.float32]:
        if self._gradient is None or self._gradient[:2] != (gx, gy):
            h, w = self.camera.height_px, self.camera.width_px
            xs = np.linspace(-0.5, 0.5, w, dtype=np.float32)
            ys = np.linspace(-0.5, 0.5, h, dtype=np.float32)
            self._gradient = (gx, gy, (1.0 + gx * xs[None, :] + gy * ys[:, None]).astype(np.float32))
        return self._gradient[2]


def _densify(polygon: list[tuple[float, float]], step_m: float) -> NDArray[np.float64]:
    """A closed polygon's vertices with extra points every ``step_m`` along each edge, shape (N, 2)."""
    out = []
    for i, a in enumerate(polygon):
        b = polygon[(i + 1) % len(polygon)]
        n = max(1, math.ceil(math.dist(a, b) / step_m))
        for k in range(n):
            t = k / n
            out.append((a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])))
    return np.asarray(out, dtype=np.float64)


__all__ = ["MarkerPlacement", "RobotState", "SceneRenderer", "linear_blur_kernel", "marker_corners_local"]
