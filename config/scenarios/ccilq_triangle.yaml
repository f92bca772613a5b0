# CCILQ formation benchmark, triangle (seed Fig. 3; §2.4: 3 robots, 45 s to converge in the seed).
# The seed's figure has no coordinates. Interpretation: the triangle of the seed's scenario 4 (leader
# and one follower abreast at x = 3, the third robot 0.5 m ahead between them), facing -x, to the same
# triangle translated by (-5.5, 0); no obstacles (the seed's CCILQ runs had none: §6.1).
name: ccilq_triangle
arena: {x: [-3.5, 3.5], y: [-1.5, 1.5]}   # metres: the lab floor of the seed's figures
robots:
  - {id: jetbot1, radius: 0.08, start: [3.0, 0.41, 3.1416], goal: [-2.5, 0.41]}
  - {id: jetbot2, radius: 0.08, start: [3.0, -0.14, 3.1416], goal: [-2.5, -0.14]}
  - {id: jetbot3, radius: 0.08, start: [2.5, 0.14, 3.1416], goal: [-3.0, 0.14]}
formation: {leader: jetbot1}   # offsets r_lf from the goal triangle: (0, -0.55) and (-0.5, -0.27)
weights: {goal: 0.35, smooth: 0.45, ref: 0.1, leader: 0.1}   # the seed's normalised w* (§4.3)
limits: {v_max: 0.3, omega_max: 2.0}                            # m/s, rad/s (JetBot)
d_min: 0.2   # m: two radii (0.16 m) times a safety factor of 1.25 (seed §3.2.3)
planner: {kind: ccilq}
