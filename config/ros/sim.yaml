# formation-sim-node parameters, with their defaults (formation_planner.ros.settings.SimNodeSettings).
#   formation-sim-node --ros-args --params-file config/ros/sim.yaml
# (live): may be set while the node runs (formation-param set NODE NAME VALUE); every other one is read-only.
/**:
  ros__parameters:
    scenario_file: config/scenarios/seed_4.yaml  # robots (ids, start poses)
    robots: []                     # robots to simulate (empty: every robot of the scenario)
    rate_hz: 30.0                  # Hz: pose rate (a camera's frame rate); motion is integrated exactly
    pose_noise_m: 0.0              # (live) m: std of the measured position noise
    heading_noise_rad: 0.0         # (live) rad: std of the measured heading noise
    process_noise: 0.0             # (live) m/sqrt(s): position noise of the motion while moving
    slip: 0.0                      # (live) fraction of commanded v and omega lost (0 <= slip < 1)
    cmd_latency_s: 0.0             # (live) s: cmd_vel arrival -> wheels follow it
    cmd_timeout_s: 0.25            # (live) s: no cmd_vel for this long -> the robot stops (jetbot-motors' default)
    pose_latency_s: 0.0            # (live) s: capture (the stamp) -> publication, like a tracker's processing
    seed: 0                        # noise seed
    publish_pose: true             # false: poses only from a tracker rendering /<id>/ground_truth
    publish_ground_truth: true     # publish the true pose on /<id>/ground_truth
    cmd_vel_stamped: false         # true: subscribe to TwistStamped commands
    obstacle_rate_hz: 10.0         # Hz: the scenario's moving/appearing obstacles on /formation/obstacles (0: off)
    obstacle_clock: first_motion   # their clock starts at the first non-zero command (or: start)
