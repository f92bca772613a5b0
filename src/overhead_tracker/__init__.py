"""Overhead-camera tracker of the formation stack: ArUco markers on JetBots -> ``/<id>/pose``.

An overhead camera sees one ArUco marker on top of each robot and fixed markers on the floor. The
camera pose over the floor is solved from the floor markers (``cv2.solvePnP``); each robot's pose is
found by intersecting its marker corners' undistorted viewing rays with the horizontal plane at the
marker's height (not the floor: a 10 cm high marker seen from 3.2 m would otherwise be placed up to
~10 cm too far out at the arena's ends).

Modules (none but :mod:`.node` and the entry script import rclpy, so this package imports without ROS):

* :mod:`.config`, :mod:`.camera`, :mod:`.settings`, :mod:`.inputs` - validated inputs (YAML)
* :mod:`.detection` - ArUco detection with sub-pixel corners
* :mod:`.intrinsics` - intrinsic calibration from ChArUco views, the printable board
* :mod:`.calibration` - camera pose from the floor markers, ``CAL.yaml``
* :mod:`.geometry` - pure planar helpers
* :mod:`.tracker` - :class:`~.tracker.Tracker`: frame -> poses / missing robots
* :mod:`.render` - synthetic renderer (tests, benchmark, synthetic camera)
* :mod:`.baseline` - the floor-plane homography, for comparison
* :mod:`.sources`, :mod:`.rosimage`, :mod:`.status`, :mod:`.live_config` - the live node's pure parts
* :mod:`.node` - the rclpy node; :mod:`.cli` and :mod:`.bench` - console scripts

Console scripts: ``overhead-calibrate-intrinsics`` (camera intrinsics from a ChArUco board),
``overhead-calibrate`` (camera pose from the floor markers), ``overhead-tracker`` (``--offline`` or
live), ``tracker-bench``.
"""

from __future__ import annotations

from .exceptions import TrackerError

__all__ = ["TrackerError"]
