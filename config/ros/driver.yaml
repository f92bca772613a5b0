# jetbot-driver parameters, with their defaults (jetbot_driver.settings.DriverSettings).
#   jetbot-driver --ros-args -r __ns:=/jetbot1 --params-file config/ros/driver.yaml
# Every key is optional: a driver started with no parameters file uses exactly these values.
# (live): may be set while the node runs (formation-param set NODE NAME VALUE); every other one is read-only.
/**:
  ros__parameters:
    control_rate_hz: 20.0          # Hz: control loop and cmd_vel rate (a stop comes within one period)
    timeouts:
      pose_timeout_s: 0.5          # (live) s: newest pose older than this (stamp or arrival) -> zero velocity
      plan_timeout_s: 1.5          # (live) s: plan older than this (header stamp or arrival) -> zero velocity
    limits:                        # the robot's command limits (every command is saturated to them)
      v_max: 0.3                   # (live) m/s
      omega_max: 2.0               # (live) rad/s
      v_min: 0.0                   # (live) m/s (0: never drive backwards)
    gains:                         # Kanayama tracking law (jetbot_driver.controller.TrackingGains)
      k_x: 2.0                     # (live) 1/s, along-track
      k_y: 40.0                    # (live) 1/m^2, cross-track
      k_theta: 6.0                 # (live) 1/m, heading
      k_rho: 1.5                   # (live) 1/s, point stabilisation (reference at rest)
      k_alpha: 3.0                 # (live) 1/s, point stabilisation turn
      v_rest: 0.002                # (live) m/s: slower reference counts as at rest
      arrive_tolerance: 0.01       # (live) m: at rest this close to the reference -> stop
      turn_in_place: 0.5           # (live) rad: at rest, turn on the spot above this bearing error
      heading_tolerance: 0.05      # (live) rad: at rest on the point, no heading correction below this
    latency_compensation: true     # (live) predict the pose from its capture stamp to now with the sent commands
    cmd_vel_stamped: false         # true: publish geometry_msgs/TwistStamped (Nav2, ros2_control)
    base_frame: base_link          # frame_id of a stamped command
    status_period_s: 0.5           # (live) s: driver_status period (also sent on every change)
    diagnostics_period_s: 1.0      # s: period of the report on /diagnostics
    startup_hold_s: 1.0            # s: after start, zero this long unless an e-stop message arrives first
    estop_wait_s: 3.0              # s: ...or up to this long while a known e-stop publisher's latched value is due
    barrier:                       # the control-barrier safety filter on every command (jetbot_driver.barrier)
      enabled: true                # false only for comparisons: a robot should never run without it
      obstacle_rate: 8.0           # (live) 1/s: clearance from obstacles and walls may shrink at most at rate * clearance
      pair_rate: 8.0               # (live) 1/s: the same for the distance to other robots
      obstacle_margin: 0.002       # (live) m kept beyond the body radius (obstacles, walls)
      pair_margin: 0.002           # (live) m kept beyond d_min (robots)
      own_share: 0.5               # (live) this robot's share of a pair's allowed approach (reciprocal)
    neighbour_window_s: 0.3        # (live) s of the other robots' poses for their velocity estimates
# The motors are not the driver's: jetbot-motors drives them from cmd_vel (config/ros/motors.yaml).
