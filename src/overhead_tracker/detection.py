"""ArUco marker detection (OpenCV >= 4.7 ``cv2.aruco.ArucoDetector``) on whole frames or windows.

Corners are refined to sub-pixel accuracy (``CORNER_REFINE_SUBPIX``) in the raw, distorted image; the
geometry undistorts them afterwards (undistorting the image would cost a remap of every pixel).

Entry points
------------
:class:`MarkerDetector`
    ``detect(gray)`` on a whole frame, ``detect_windows(gray, windows)`` on regions of interest.
:func:`to_gray`
    A uint8 grey image from a grey or BGR frame, with a clear error for anything else.
:class:`MarkerDetection`
    One detected marker: id and four corners (px, ArUco order).
:func:`merge_windows`
    Merge overlapping windows so that no marker is seen twice.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from .exceptions import ImageError
from .settings import DetectorSettings

#: A window ``(x0, y0, x1, y1)`` in pixel indices, half-open: columns x0..x1-1, rows y0..y1-1.
Window = tuple[int, int, int, int]


@dataclass(frozen=True, eq=False)
class MarkerDetection:
    """One detected marker.

    Attributes
    ----------
    marker_id : int
    corners_px : ndarray, shape (4, 2), px
        Top-left, top-right, bottom-right, bottom-left of the printed marker, in full-frame pixel
        coordinates (distorted image).
    """

    marker_id: int
    corners_px: NDArray[np.float64]

    @property
    def center_px(self) -> NDArray[np.float64]:
        """Mean of the corners, shape (2,), px."""
        return np.asarray(self.corners_px.mean(axis=0))


def to_gray(image: NDArray[np.generic]) -> NDArray[np.uint8]:
    """A 2-D uint8 grey image from a grey (H, W), (H, W, 1), BGR (H, W, 3) or BGRA (H, W, 4) uint8 frame.

    Raises
    ------
    ImageError
        For another dtype or shape.
    """
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8:
        raise ImageError(f"frames must be uint8 arrays, got {getattr(image, 'dtype', type(image).__name__)}")
    if image.ndim == 2:
        return np.asarray(image, dtype=np.uint8)
    if image.ndim == 3 and image.shape[2] == 1:
        return np.asarray(image[:, :, 0])
    if image.ndim == 3 and image.shape[2] == 3:
        return np.asarray(cv2.cvtColor(np.asarray(image, dtype=np.uint8), cv2.COLOR_BGR2GRAY), dtype=np.uint8)
    if image.ndim == 3 and image.shape[2] == 4:
        return np.asarray(
            cv2.cvtColor(np.asarray(image, dtype=np.uint8), cv2.COLOR_BGRA2GRAY), dtype=np.uint8
        )
    raise ImageError(f"frames must be grey (H, W) or BGR (H, W, 3), got shape {image.shape}")


def merge_windows(windows: list[Window]) -> list[Window]:
    """Merge overlapping or touching windows into their bounding boxes until none overlap."""
    out = list(windows)
    changed = True
    while changed:
        changed = False
        merged: list[Window] = []
        for w in out:
            for i, m in enumerate(merged):
                if w[0] <= m[2] and m[0] <= w[2] and w[1] <= m[3] and m[1] <= w[3]:
                    merged[i] = (min(w[0], m[0]), min(w[1], m[1]), max(w[2], m[2]), max(w[3], m[3]))
                    changed = True
                    break
            else:
                merged.append(w)
        out = merged
    return out


def _parameters(s: DetectorSettings, min_perimeter_rate: float) -> cv2.aruco.DetectorParameters:
    p = cv2.aruco.DetectorParameters()
    p.adaptiveThreshWinSizeMin = s.adaptive_thresh_win_min_px
    p.adaptiveThreshWinSizeMax = max(s.adaptive_thresh_win_max_px, s.adaptive_thresh_win_min_px)
    p.adaptiveThreshWinSizeStep = s.adaptive_thresh_win_step_px
    p.minMarkerPerimeterRate = min_perimeter_rate
    p.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    p.cornerRefinementWinSize = s.corner_refinement_win_size_px
    if hasattr(p, "relativeCornerRefinmentWinSize"):  # OpenCV >= 4.8 (sic: OpenCV's spelling)
        p.relativeCornerRefinmentWinSize = s.relative_corner_refinement_win
    p.cornerRefinementMaxIterations = s.corner_refinement_max_iterations
    p.cornerRefinementMinAccuracy = s.corner_refinement_min_accuracy_px
    p.perspectiveRemovePixelPerCell = s.perspective_remove_pixel_per_cell
    p.perspectiveRemoveIgnoredMarginPerCell = s.perspective_remove_ignored_margin_per_cell
    return p


class MarkerDetector:
    """ArUco detection with sub-pixel corners, on whole frames or on windows.

    Parameters
    ----------
    dictionary : str
        Predefined dictionary name, e.g. ``DICT_4X4_50`` (validated by :mod:`overhead_tracker.config`).
    settings : DetectorSettings

    Notes
    -----
    Not thread-safe: give every thread its own detector.
    """

    def __init__(self, dictionary: str, settings: DetectorSettings | None = None) -> None:
        settings = settings or DetectorSettings()
        self.settings = settings
        self.dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
        self._frame = cv2.aruco.ArucoDetector(
            self.dictionary, _parameters(settings, settings.min_marker_perimeter_rate)
        )
        self._window = cv2.aruco.ArucoDetector(
            self.dictionary, _parameters(settings, settings.window_min_marker_perimeter_rate)
        )

    @staticmethod
    def _collect(corners: Any, ids: Any, dx: int, dy: int) -> list[MarkerDetection]:
        """Detections from ``detectMarkers`` output (corners (1, 4, 2) each, ids (N, 1) or None)."""
        if ids is None:
            return []
        offset = np.array([dx, dy], dtype=np.float64)
        return [
            MarkerDetection(int(i), np.asarray(c, dtype=np.float64).reshape(4, 2) + offset)
            for c, i in zip(corners, ids.ravel(), strict=True)
        ]

    def detect(self, gray: NDArray[np.uint8]) -> list[MarkerDetection]:
        """All markers of the dictionary in a whole grey frame (see :func:`to_gray`)."""
        corners, ids, _ = self._frame.detectMarkers(gray)
        return self._collect(corners, ids, 0, 0)

    def detect_windows(self, gray: NDArray[np.uint8], windows: list[Window]) -> list[MarkerDetection]:
        """Markers inside windows of a grey frame; overlapping windows are merged first.

        Parameters
        ----------
        gray : ndarray, shape (H, W), uint8
        windows : list of (x0, y0, x1, y1)
            Half-open pixel index ranges; clipped to the frame.

        Returns
        -------
        list of MarkerDetection
            Corners in full-frame coordinates.
        """
        h, w = gray.shape[:2]
        clipped = []
        for x0, y0, x1, y1 in windows:
            cx0, cy0, cx1, cy1 = max(0, x0), max(0, y0), min(w, x1), min(h, y1)
            if cx1 - cx0 >= 8 and cy1 - cy0 >= 8:
                clipped.append((cx0, cy0, cx1, cy1))
        out: list[MarkerDetection] = []
        for x0, y0, x1, y1 in merge_windows(clipped):
            crop = np.ascontiguousarray(gray[y0:y1, x0:x1])
            pad = self.settings.window_pad_px
            if pad > 0:
                crop = np.asarray(
                    cv2.copyMakeBorder(crop, pad, pad, pad, pad, cv2.BORDER_REPLICATE), np.uint8
                )
            corners, ids, _ = self._window.detectMarkers(crop)
            out.extend(self._collect(corners, ids, x0 - pad, y0 - pad))
        return out
