"""Console scripts of :mod:`overhead_tracker`.

``overhead-calibrate-intrinsics``, ``overhead-calibrate``, ``overhead-tracker`` and ``tracker-bench``.

Each ``main(argv) -> int`` catches :class:`~overhead_tracker.exceptions.TrackerError`, prints one line
to stderr and returns 2.
"""
