# jetbot-motors parameters, with their defaults (jetbot_driver.motor_settings.MotorsNodeSettings).
#   jetbot-motors --ros-args -r __ns:=/jetbot1 --params-file config/ros/motors.yaml -p motors.backend:=motorkit
# Every key is optional: a motors node started with no parameters file uses exactly these values.
# (live): may be set while the node runs (formation-param set NODE NAME VALUE); every other one is read-only.
/**:
  ros__parameters:
    cmd_timeout_s: 0.25            # (live) s: no cmd_vel for this long -> wheels zeroed (formation-sim-node: same)
    startup_hold_s: 1.0            # s: after start, commands ignored this long (or until an e-stop message)
    estop_wait_s: 3.0              # s: ...or up to this long while a known e-stop publisher's latched value is due
    watchdog_rate_hz: 50.0         # Hz: the timeout's own thread checks this often
    cmd_vel_stamped: false         # true: subscribe to geometry_msgs/TwistStamped (driver's cmd_vel_stamped)
    diagnostics_period_s: 1.0      # s: period of the report on /diagnostics
    motors:
      backend: none                # none (drive nothing) | motorkit (Adafruit motor HAT, [jetbot] extra)
      wheel_separation_m: 0.1016   # (live) m
      wheel_diameter_m: 0.060325   # (live) m
      max_wheel_speed_radps: 20.0  # (live) rad/s of a wheel at throttle 1 (calibrate on your robot)
      left_channel: 1              # motor HAT channel of the left wheel (1..4)
      right_channel: 2             # motor HAT channel of the right wheel (1..4)
      i2c_address: 96              # 0x60, the HAT's default
      left_scale: 1.0              # (live) trim of the left motor (-1 reverses it)
      right_scale: 1.0             # (live) trim of the right motor (-1 reverses it)
      min_throttle: 0.0            # (live) dead band: smallest non-zero throttle sent
