# formation-lab: the base station's processes, supervised (docs/lab_setup.md, "One-command bring-up").
#   formation-lab --config config/lab/lab.yaml               # the lab
#   formation-lab --config config/lab/lab.yaml --simulate    # no hardware: simulated JetBots
#   formation-lab --config config/lab/lab.yaml --check       # check this file, print the commands
# Every key is optional (the values below are the defaults unless marked "example"). Files are taken
# as absolute paths, relative to the working directory, or relative to the repository.

scenario_file: config/scenarios/seed_4.yaml   # arena, obstacles, robots: the planner's and the recorder's
logs: runs/logs               # each run logs into runs/logs/<start time>/: <child>.log, supervisor.log
stop_grace_s: 5.0             # s: after Ctrl-C, a child still running this long after SIGINT is killed

ros:                          # the ROS environment of every child
  domain_id: null             # ROS_DOMAIN_ID (null: the shell's); the same on every machine of the lab
  discovery_range: SUBNET     # ROS_AUTOMATIC_DISCOVERY_RANGE: SUBNET (the lab's machines), LOCALHOST, OFF
  static_peers: []            # ROS_STATIC_PEERS, e.g. [192.168.1.21, 192.168.1.22] where Wi-Fi drops multicast
  rmw_implementation: rmw_fastrtps_cpp

restart:                      # a child that exits is started again, with back-off
  mode: on_failure            # on_failure (non-zero exit or signal), always, never
  initial_backoff_s: 1.0      # s: first delay
  multiplier: 2.0             # each quick failure doubles it...
  max_backoff_s: 30.0         # s: ...up to this
  reset_after_s: 30.0         # s: a child that ran this long starts again at initial_backoff_s
  max_restarts: 0             # restarts in a row before giving up (0: never give up)
  fatal_exit_codes: [2]       # never restarted: exit 2 is a bad parameter or file (see its log)

planner:                      # formation-planner (config/ros/planner.yaml lists its parameters)
  enabled: true
  params_file: config/ros/planner.yaml
  parameters:                 # -p name:=value after the file (the scenario is scenario_file above)
    planner: scenario         # milp, ccilq, or the scenario's planner.kind

tracker:                      # overhead-tracker on the lab's camera (config/tracker/README.md)
  enabled: true
  params_file: ""             # e.g. a tracker.params.yaml of your own
  parameters:                 # example: a V4L2 camera with its intrinsics and camera pose
    source: device
    device: "0"               # /dev/video0
    camera_file: config/tracker/camera_synthetic.yaml       # example: use your overhead-calibrate-intrinsics file
    calibration_file: config/tracker/calibration_synthetic.yaml  # example: your overhead-calibrate CAL.yaml

recorder:                     # formation-record: the stack's topics to a rosbag2 MCAP recording
  enabled: true
  out: runs/{time}.mcap       # {time}: the start time; a restarted recorder writes a new file

webview:                      # formation-webview, the live view (docs/world_view.md), if installed
  enabled: false              # or formation-lab --webview / --no-webview
  command: formation-webview
  params_file: ""
  parameters: {}
