# One ArUco marker on top of each JetBot: marker x axis (left edge -> right edge as printed) = heading.
# marker_size: side of the black square (m); marker_height: height of its face above the floor (m).
robots:
  jetbot1: {marker_id: 1, marker_size: 0.08, marker_height: 0.10}
  jetbot2: {marker_id: 2, marker_size: 0.08, marker_height: 0.10}
  jetbot3: {marker_id: 3, marker_size: 0.08, marker_height: 0.10}
  jetbot4: {marker_id: 4, marker_size: 0.08, marker_height: 0.10}
# A person or a robot that is not ours, carrying a marker: kind obstacle and the radius (m) to keep
# clear of; it goes to the planner as a moving disc on /formation/obstacles (config/tracker/README.md).
#  person1: {kind: obstacle, marker_id: 20, marker_size: 0.15, marker_height: 1.0, radius: 0.3}
