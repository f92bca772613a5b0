"""The formation stack's message layer on standard ROS 2 interfaces.

The one place for topic names, frame ids and QoS settings (:mod:`formation_msgs_py.names`, no ROS
import), and for the conversions between the planner's types and ROS messages
(:mod:`formation_msgs_py.convert`, needs the ROS message packages).
"""
