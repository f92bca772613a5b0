# Seed appendix, Fig. 22: four robots in a diamond with 3 obstacle(s).
# Obstacles: the seed's L, b matrices (§4.1) are garbled (b printed as a 4x2 matrix with misplaced
# signs). Read as axis-aligned boxes: obstacle 0 is x in [1, 2], y in [-0.4, 0.6]; obstacle 1 is
# x in [-2, -1], y in [-0.95, 0]; obstacle 2 is x in [-2, -1], y in [0.3, 1.2], leaving a 0.3 m
# narrow passage at 0 < y < 0.3 between obstacles 1 and 2.
# The appendix gives no coordinates: a diamond of side 0.55 m (corners 0.389 m from its centre),
# heading -x, centred at (2.9, 0.135) at the start and (-2.6, 0.135) at the goal (an interpretation).
name: diamond_3
arena: {x: [-3.5, 3.5], y: [-1.5, 1.5]}   # metres: the lab floor of the seed's figures
robots:
  - {id: jetbot1, radius: 0.08, start: [2.511, 0.135, 3.1416], goal: [-2.989, 0.135]}   # front, leader
  - {id: jetbot2, radius: 0.08, start: [2.9, 0.524, 3.1416], goal: [-2.6, 0.524]}
  - {id: jetbot3, radius: 0.08, start: [2.9, -0.254, 3.1416], goal: [-2.6, -0.254]}
  - {id: jetbot4, radius: 0.08, start: [3.289, 0.135, 3.1416], goal: [-2.211, 0.135]}   # rear
obstacles:
  - {name: obstacle_0, vertices: [[1.0, -0.4], [2.0, -0.4], [2.0, 0.6], [1.0, 0.6]]}
  - {name: obstacle_1, vertices: [[-2.0, -0.95], [-1.0, -0.95], [-1.0, 0.0], [-2.0, 0.0]]}
  - {name: obstacle_2, vertices: [[-2.0, 0.3], [-1.0, 0.3], [-1.0, 1.2], [-2.0, 1.2]]}
formation: {leader: jetbot1}
weights: {goal: 0.35, smooth: 0.45, ref: 0.1, leader: 0.1}   # the seed's normalised w* (§4.3)
limits: {v_max: 0.3, omega_max: 2.0}                            # m/s, rad/s (JetBot)
d_min: 0.2   # m: two radii (0.16 m) times a safety factor of 1.25 (seed §3.2.3)
