# formation-planner parameters, with their defaults (formation_planner.ros.settings.PlannerNodeSettings).
#   formation-planner --ros-args --params-file config/ros/planner.yaml
# (live): may be set while the node runs (formation-param set NODE NAME VALUE); every other one is read-only.
/**:
  ros__parameters:
    scenario_file: config/scenarios/seed_4.yaml  # arena, obstacles, robots (relative: to cwd, then the repo)
    planner: scenario              # milp | ccilq | scenario (the scenario's planner.kind)
    replan_rate_hz: 10.0           # (live) Hz: replans run on a worker thread, never in a callback
    pose_timeout_s: 0.5            # (live) s: older pose -> robot is an obstacle at its last position, others hold
    goal_tolerance_m: 0.03         # (live) m: every robot this close -> goal_reached, the robots hold there
    goal_hysteresis: 2.0           # (live) replanning resumes beyond goal_tolerance_m * this
    hold_lead_s: 0.1               # (live) s: a held robot stops where its plan puts it this far ahead
    markers_period_s: 0.5          # (live) s: /formation/markers period
    use_scenario_goals: false      # true: the scenario file's goals are in force from the start
    safety_margin_m: -1.0          # m: safety_margin override of the planner that runs (negative: the scenario's)
    time_limit_s: 0.0              # (live) s: time_limit per replan override of the planner that runs (0: the scenario's)
    deadline_s: 0.08               # (live) s: hard deadline per replan (solver in a worker process; late -> reactive plan); 0: off
    goal_state_file: auto          # last accepted goal, for a restart ("auto": $XDG_STATE_HOME/formation-stack/
                                   #   planner_goal_domain<ROS_DOMAIN_ID>.json; "": not kept)
    restore_goal: true             # on start, resume the goal of goal_state_file
    restore_goal_max_age_s: 600.0  # s: ...if a planner had it in force at most this long ago
    goal_state_period_s: 5.0       # (live) s: goal_state_file is rewritten this often while a goal is in force
    diagnostics_period_s: 1.0      # s: period of the report on /diagnostics
    fallback_warn_fraction: 0.25   # (live) diagnostics WARN when more of the recent replans fell back
    uncontrolled:                  # a robot whose measured motion leaves its plan (formation_planner.ros.tracking)
      enabled: true                # (live) false: nobody is judged uncontrolled
      position_error_p99_m: 0.06   # (live) m: p99 of the position error of robots following their plans (measured)
      velocity_error_p99_mps: 0.08 # (live) m/s: p99 of the velocity error (measured)
      threshold_multiple: 3.0      # (live) beyond this multiple of either p99 -> leaving its plan
      lookback_s: 0.0              # (live) s: position error against the plan in force this long before the pose
      window_s: 0.4                # (live) s: least-squares velocity over this window of poses
      persist_s: 0.2               # (live) s: beyond a threshold this long -> uncontrolled
      clear_s: 1.0                 # (live) s: within both thresholds this long -> controlled again
      grace_s: 1.0                 # (live) s: nothing judged this long after the e-stop is released
    goal_pose:                     # a PoseStamped on /formation/goal_pose (RViz/Foxglove "2D Goal Pose") places this
                                   #   formation at the pose, facing its heading; an accepted JSON shape goal sets all three
      shape: V                     # (live) line, column, triangle, diamond, square or V (V fits any number of robots)
      spacing_m: 0.55              # (live) m between neighbouring slots
      leader: auto                 # (live) robot id, or auto: the leader in force
