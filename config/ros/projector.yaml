# formation-projector parameters, with their defaults (floor_projector.node.ProjectorNodeSettings).
#   formation-projector --ros-args --params-file config/ros/projector.yaml -p homography_file:=PROJECTOR.yaml
# homography_file (required) is written by formation-projector-calibrate solve (docs/world_view.md);
# headless_dir (unset: full screen) writes PNG frames there instead of opening the window.
/**:
  ros__parameters:
    max_frames: 0                  # headless: stop after this many frames (0: never)
    rate_hz: 20.0                  # Hz: frames drawn
    display: 0                     # the display the full-screen window opens on (the projector's)
    mask_robots: true              # black discs over the robots: never light their ArUco markers
    robots: []                     # robots to draw from the start; empty: those /formation/status names
    marker_topics: [/formation/markers]  # MarkerArray topics read by namespace (arena, obstacles, goals)
    obstacle_topics: []            # MarkerArray topics on which every shape is an obstacle (live obstacles)
    latched_markers: true          # subscribe to marker/obstacle topics transient-local
    pose_timeout_s: 1.0            # s: robots older than this are still masked at their last pose
    robot_radius_m: 0.1            # m: a robot's radius until its goal slot gives it
