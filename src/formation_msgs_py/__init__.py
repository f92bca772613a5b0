"""The formation stack's message layer on standard ROS 2 interfaces.

The one place for topic names, frame ids and QoS settings (:mod:`formation_msgs_py.names`), the goal
formation's typed API and JSON wire form (:mod:`.goal`), the planner status schema (:mod:`.status`),
the RViz markers (:mod:`.markers`) and the conversions between the planner's types and ROS messages
(:mod:`.convert`). None of these import ROS at module level (``convert`` imports the message packages
inside its functions). :mod:`.qos` (rclpy QoS profiles) and :mod:`.runtime` (parameters from
settings dataclasses, signal-safe spinning of entry scripts) import rclpy.
"""
