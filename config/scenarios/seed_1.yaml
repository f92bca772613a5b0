# Seed scenario 1 (§4.1, Fig. 6): a single robot, one obstacle between its start and goal.
# Obstacles: the seed's L, b matrices (§4.1) are garbled (b printed as a 4x2 matrix with misplaced
# signs). Read as axis-aligned boxes: obstacle 0 is x in [1, 2], y in [-0.4, 0.6]; obstacle 1 is
# x in [-2, -1], y in [-0.95, 0]; obstacle 2 is x in [-2, -1], y in [0.3, 1.2], leaving a 0.3 m
# narrow passage at 0 < y < 0.3 between obstacles 1 and 2.
# The seed gives no start heading; the robot starts facing its goal (theta = pi).
name: seed_1
arena: {x: [-3.5, 3.5], y: [-1.5, 1.5]}   # metres: the lab floor of the seed's figures
robots:
  - {id: jetbot1, radius: 0.08, start: [3.0, 0.41, 3.1416], goal: [-3.0, 0.41]}
obstacles:
  - {name: obstacle_0, vertices: [[1.0, -0.4], [2.0, -0.4], [2.0, 0.6], [1.0, 0.6]]}
formation: {leader: jetbot1}
weights: {goal: 0.35, smooth: 0.45, ref: 0.1, leader: 0.1}   # the seed's normalised w* (§4.3)
limits: {v_max: 0.3, omega_max: 2.0}                            # m/s, rad/s (JetBot)
d_min: 0.2   # m: two radii (0.16 m) times a safety factor of 1.25 (seed §3.2.3)
