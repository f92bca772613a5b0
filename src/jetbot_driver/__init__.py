"""JetBot driver: pure trajectory-tracking control and differential-drive kinematics, and the ROS 2 node
that runs them on a robot.

Pure modules (no ROS, no solver stack; what a JetBot needs besides rclpy): :mod:`.controller` (the
tracking law), :mod:`.kinematics` (wheel speeds and throttles), :mod:`.safety` (when to stop),
:mod:`.core` (the control loop), :mod:`.settings` (parameters), :mod:`.backends` (motor HAT or none).
The node: :mod:`.node` and the ``jetbot-driver`` script :mod:`.cli` (import rclpy).
"""
