"""The floor projector of the formation stack: what the robots must avoid, the goal slots and the
plans, drawn in floor coordinates by a projector that looks at the floor.

Modules (none but :mod:`.node` imports rclpy; none but :mod:`.display` imports pygame):

* :mod:`.homography` - the floor -> projector homography: the ArUco calibration pattern, the solve
  from one overhead-camera frame (through the tracker's camera intrinsics and floor extrinsics), the
  YAML file
* :mod:`.draw` - a projector frame of a :class:`formation_planner.scene.WorldState` (numpy/OpenCV)
* :mod:`.synthetic` - what the overhead camera sees when the projector shows an image (tests, bench)
* :mod:`.display` - the full-screen window (pygame, the ``projector`` extra)
* :mod:`.node` - ``formation-projector``, the ROS node (full screen, or headless: PNG frames)
* :mod:`.cli` - ``formation-projector-calibrate pattern|solve``

A package of its own, not part of :mod:`overhead_tracker`: it is another device with its own
calibration file, it consumes the planner's topics like the web view does, and it only imports the
tracker's camera model, calibration and detector.
"""

from __future__ import annotations

from .exceptions import ProjectorError

__all__ = ["ProjectorError"]
