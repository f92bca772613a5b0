# Camera pose over the floor of the synthetic camera (CAL.yaml format, see overhead_tracker.calibration):
# world -> camera, X_c = R X_w + t. This is the ground truth the synthetic renderer uses: the camera at
# (0.04, -0.03, 3.2) m looking down, yawed 0.5 deg, tilted 1.0 deg about world x and -0.7 deg about y
# (CameraPose.looking_down). overhead-calibrate on a rendered frame recovers it to a fraction of a mm.
camera_name: synthetic_overhead
image_width: 1920
image_height: 1080
rvec: [3.123998513, 0.013797645, 0.018964706]   # rad
tvec: [-0.078828118, 0.025491763, 3.199318099]  # m
camera_center_m: [0.04, -0.03, 3.2]
