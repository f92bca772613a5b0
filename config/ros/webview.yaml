# formation-webview parameters, with their defaults (formation_planner.ros.webview.WebViewSettings).
#   formation-webview --ros-args --params-file config/ros/webview.yaml
# Then, in the Foxglove app: Open connection > Foxglove WebSocket > ws://<this machine>:8765 (docs/world_view.md).
/**:
  ros__parameters:
    host: 0.0.0.0                  # listen on every interface (127.0.0.1: this machine only)
    port: 8765                     # TCP port of the Foxglove WebSocket server (0: any free port, logged)
    rate_hz: 20.0                  # Hz: scene updates (each carries the whole scene)
    robots: []                     # robots to show from the start; empty: those /formation/status names
    marker_topics: [/formation/markers]  # MarkerArray topics read by namespace (arena, obstacles, goals)
    obstacle_topics: []            # MarkerArray topics on which every shape is an obstacle (live obstacles)
    latched_markers: true          # subscribe to marker/obstacle topics transient-local (late joiners see them)
    pose_timeout_s: 1.0            # s: an older pose is drawn grey, "(pose N s old)"
    robot_radius_m: 0.1            # m: a robot's radius until its goal slot gives it
