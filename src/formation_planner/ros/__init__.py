"""The formation stack's ROS 2 layer on the base station: planner node, simulated lab, demo, record,
replay, the goal and e-stop commands.

Pure modules (no rclpy; tested without a ROS context): :mod:`.settings` (node settings),
:mod:`.goals` (goal requests resolved against a scenario), :mod:`.supervisor` (the planner node's
decisions: e-stop, waiting, holding, planning, goal reached, the stop plan), :mod:`.tracking` (robots
that do not follow their plans), :mod:`.goal_state` (the goal kept across planner restarts),
:mod:`.health` (the planner's diagnostics levels), :mod:`.simlab` (simulated JetBots, with the motors
node's command timeout and e-stop), :mod:`.stops` (stop latency and travel from samples), :mod:`.bag`
(rosbag2 MCAP files with ``rosbags``) and :mod:`.report` (a recorded run to ``report.json``).

Node and script modules (import rclpy): :mod:`.planner_node` (``formation-planner``), :mod:`.sim_node`
(``formation-sim-node``), :mod:`.record` (``formation-record``), :mod:`.replay` (``formation-replay``),
:mod:`.goal_cli` (``formation-goal``), :mod:`.estop_cli` (``formation-estop``) and :mod:`.demo`
(``formation-demo``).
"""
