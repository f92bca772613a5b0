# Live tracker with the synthetic camera (overhead-tracker --ros-args --params-file THIS_FILE).
# It renders the markers of the robots from the simulator's /<id>/ground_truth poses through the
# camera model of camera_synthetic.yaml (true pose: calibration_synthetic.yaml), with motion blur,
# noise and lighting changes, and publishes /<id>/pose and /tracker/status. Empty file parameters
# take the files of this directory. Every parameter: overhead_tracker.live_config.LiveConfig.
/**:
  ros__parameters:
    source: synthetic
    robots: [jetbot1, jetbot2, jetbot3, jetbot4]   # the robots the simulator runs (in robots.yaml)
    rate_hz: 30.0                      # largest synthetic frame rate, Hz (frames follow the ground truth)
    calibration_file: ""               # empty: solve the camera pose from the floor markers
    synthetic_exposure_s: 0.01         # motion blur of moving robots, s
    synthetic_noise_dn: 2.0            # sensor noise, DN
    synthetic_gain_jitter: 0.05
    synthetic_offset_jitter_dn: 5.0
    synthetic_gradient_x: 0.15
    synthetic_gradient_y: -0.1
    ground_truth_timeout_s: 0.5
    publish_image: false               # annotated image on /tracker/image (costs ~10 ms a frame)
