# Synthetic overhead camera (ROS camera-calibration format, as written by camera_calibration).
# 1920x1080, 3.2 m above the arena centre: the 6 m x 3 m robot area fills the frame with room for the
# floor markers of the 7 m x 3 m floor. Mild barrel distortion (monotonic over the whole frame).
image_width: 1920
image_height: 1080
camera_name: synthetic_overhead
camera_matrix:
  rows: 3
  cols: 3
  data: [905.0, 0.0, 962.4, 0.0, 904.2, 538.7, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.035, 0.012, 0.0004, -0.0003, 0.0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [905.0, 0.0, 962.4, 0.0, 0.0, 904.2, 538.7, 0.0, 0.0, 0.0, 1.0, 0.0]
