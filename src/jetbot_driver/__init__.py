"""JetBot driver: pure trajectory-tracking control and differential-drive kinematics
(:mod:`jetbot_driver.controller`, :mod:`jetbot_driver.kinematics`), and the ROS 2 node that runs them
on a robot."""
