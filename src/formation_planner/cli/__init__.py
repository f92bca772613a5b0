"""Entry scripts of :mod:`formation_planner` (``formation-sim``, ``formation-bench``)."""
