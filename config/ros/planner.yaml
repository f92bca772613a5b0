# formation-planner parameters, with their defaults (formation_planner.ros.settings.PlannerNodeSettings).
#   formation-planner --ros-args --params-file config/ros/planner.yaml
/**:
  ros__parameters:
    scenario_file: config/scenarios/seed_4.yaml  # arena, obstacles, robots (relative: to cwd, then the repo)
    planner: scenario              # milp | ccilq | scenario (the scenario's planner.kind)
    replan_rate_hz: 10.0           # Hz: replans run on a worker thread, never in a callback
    pose_timeout_s: 0.5            # s: older pose -> robot is an obstacle at its last position, others hold
    goal_tolerance_m: 0.03         # m: every robot this close -> goal_reached, the robots hold there
    goal_hysteresis: 2.0           # replanning resumes beyond goal_tolerance_m * this
    hold_lead_s: 0.1               # s: a held robot stops where its plan puts it this far ahead
    markers_period_s: 0.5          # s: /formation/markers period
    use_scenario_goals: false      # true: the scenario file's goals are in force from the start
    safety_margin_m: -1.0          # m: MILP safety_margin override (negative: the scenario's)
    time_limit_s: 0.0              # s: MILP time_limit per replan override (0: the scenario's)
