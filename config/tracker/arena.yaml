# Floor of the 7 m x 3 m arena (world frame: metres, x along the long side, z up, origin at the centre).
# Floor markers lie flat, printed upright: marker x axis = world x. Centre (m) and side (m) of the black
# square; each has a white quiet zone of one cell around it. Ids 40..47 leave 0..39 for robots.
aruco_dictionary: DICT_4X4_50
extent: {x: [-3.5, 3.5], y: [-1.5, 1.5]}
floor_markers:
  40: {center: [-3.10, -1.30], size: 0.15}   # corners (just outside the 6 m x 3 m robot area)
  41: {center: [3.10, -1.30], size: 0.15}
  42: {center: [3.10, 1.30], size: 0.15}
  43: {center: [-3.10, 1.30], size: 0.15}
  44: {center: [-3.10, 0.0], size: 0.15}     # short-edge midpoints
  45: {center: [3.10, 0.0], size: 0.15}
  46: {center: [0.0, -1.40], size: 0.15}     # long-edge midpoints
  47: {center: [0.0, 1.40], size: 0.15}
