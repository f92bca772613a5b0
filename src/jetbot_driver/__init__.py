"""JetBot driver: pure trajectory-tracking control and differential-drive kinematics, and the two ROS 2
nodes of a robot: the driver (plan -> ``cmd_vel``) and the motors node (``cmd_vel`` -> motor HAT).

Pure modules (no ROS, no solver stack; what a JetBot needs besides rclpy): :mod:`.controller` (the
tracking law), :mod:`.kinematics` (wheel speeds and throttles), :mod:`.safety` (when the driver
stops), :mod:`.core` (the control loop), :mod:`.settings` (driver parameters), :mod:`.motors` (the
motors node's command timeout and e-stop), :mod:`.motor_settings` (its parameters), :mod:`.backends`
(motor HAT or none), :mod:`.health` (diagnostics levels). The nodes: :mod:`.node` with the
``jetbot-driver`` script :mod:`.cli`, and :mod:`.motors_node` with ``jetbot-motors`` and
``jetbot-motors-off`` in :mod:`.motors_cli` (import rclpy; ``jetbot-motors-off`` does not).
"""
