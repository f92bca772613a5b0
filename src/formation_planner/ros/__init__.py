"""The formation stack's ROS 2 layer on the base station: planner node, simulated lab, demo, record,
replay and the goal command.

Pure modules (no rclpy; tested without a ROS context): :mod:`.settings` (node settings),
:mod:`.goals` (goal requests resolved against a scenario), :mod:`.supervisor` (the planner node's
decisions: waiting, holding, planning, goal reached), :mod:`.simlab` (simulated JetBots), :mod:`.bag`
(rosbag2 MCAP files with ``rosbags``) and :mod:`.report` (a recorded run to ``report.json``).

Node and script modules (import rclpy): :mod:`.planner_node` (``formation-planner``), :mod:`.sim_node`
(``formation-sim-node``), :mod:`.record` (``formation-record``), :mod:`.replay` (``formation-replay``),
:mod:`.goal_cli` (``formation-goal``) and :mod:`.demo` (``formation-demo``).
"""
