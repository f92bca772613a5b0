# Seed scenario 3 (§4.1, Fig. 8): three robots in a triangle, one obstacle.
# Obstacles: the seed's L, b matrices (§4.1) are garbled (b printed as a 4x2 matrix with misplaced
# signs). Read as axis-aligned boxes: obstacle 0 is x in [1, 2], y in [-0.4, 0.6]; obstacle 1 is
# x in [-2, -1], y in [-0.95, 0]; obstacle 2 is x in [-2, -1], y in [0.3, 1.2], leaving a 0.3 m
# narrow passage at 0 < y < 0.3 between obstacles 1 and 2.
# Starts and goals: the seed's boundary conditions for this scenario are garbled (robot 1's start is
# printed twice, robot 2's start and robot 1's goal are missing, and the goals it does give, robot 0
# at (-3, 0.41) and robot 2 at (-2.5, 0.14), would mirror the triangle). Interpretation: the starts
# of scenario 4 (the same triangle) and goals that keep the triangle, translated by (-5.5, 0) as in
# scenario 4. Robot indices 0, 1, 2 of the seed are jetbot1, jetbot2, jetbot3; jetbot1 leads.
name: seed_3
arena: {x: [-3.5, 3.5], y: [-1.5, 1.5]}   # metres: the lab floor of the seed's figures
robots:
  - {id: jetbot1, radius: 0.08, start: [3.0, 0.41, 3.1416], goal: [-2.5, 0.41]}
  - {id: jetbot2, radius: 0.08, start: [3.0, -0.14, 3.1416], goal: [-2.5, -0.14]}
  - {id: jetbot3, radius: 0.08, start: [2.5, 0.14, 3.1416], goal: [-3.0, 0.14]}
obstacles:
  - {name: obstacle_0, vertices: [[1.0, -0.4], [2.0, -0.4], [2.0, 0.6], [1.0, 0.6]]}
formation: {leader: jetbot1}   # offsets r_lf from the goal triangle: (0, -0.55) and (-0.5, -0.27)
weights: {goal: 0.35, smooth: 0.45, ref: 0.1, leader: 0.1}   # the seed's normalised w* (§4.3)
limits: {v_max: 0.3, omega_max: 2.0}                            # m/s, rad/s (JetBot)
d_min: 0.2   # m: two radii (0.16 m) times a safety factor of 1.25 (seed §3.2.3)
