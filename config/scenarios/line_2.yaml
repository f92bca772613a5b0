# Seed appendix, Fig. 18: two robots in a line (abreast) with 2 obstacle(s).
# Obstacles: the seed's L, b matrices (§4.1) are garbled (b printed as a 4x2 matrix with misplaced
# signs). Read as axis-aligned boxes: obstacle 0 is x in [1, 2], y in [-0.4, 0.6]; obstacle 1 is
# x in [-2, -1], y in [-0.95, 0]; obstacle 2 is x in [-2, -1], y in [0.3, 1.2], leaving a 0.3 m
# narrow passage at 0 < y < 0.3 between obstacles 1 and 2.
# The appendix gives no coordinates: the two rear robots of the seed's triangle, same goals as
# scenario 4 (an interpretation).
name: line_2
arena: {x: [-3.5, 3.5], y: [-1.5, 1.5]}   # metres: the lab floor of the seed's figures
robots:
  - {id: jetbot1, radius: 0.08, start: [3.0, 0.41, 3.1416], goal: [-2.5, 0.41]}
  - {id: jetbot2, radius: 0.08, start: [3.0, -0.14, 3.1416], goal: [-2.5, -0.14]}
obstacles:
  - {name: obstacle_0, vertices: [[1.0, -0.4], [2.0, -0.4], [2.0, 0.6], [1.0, 0.6]]}
  - {name: obstacle_1, vertices: [[-2.0, -0.95], [-1.0, -0.95], [-1.0, 0.0], [-2.0, 0.0]]}
formation: {leader: jetbot1}   # offset r_lf (0, -0.55)
weights: {goal: 0.35, smooth: 0.45, ref: 0.1, leader: 0.1}   # the seed's normalised w* (§4.3)
limits: {v_max: 0.3, omega_max: 2.0}                            # m/s, rad/s (JetBot)
d_min: 0.2   # m: two radii (0.16 m) times a safety factor of 1.25 (seed §3.2.3)
