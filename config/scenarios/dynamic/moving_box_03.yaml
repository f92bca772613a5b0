# A 0.4 m box crossing the formation's path at 0.3 m/s (issue 12).
# Three robots abreast (line, 0.55 m apart) drive from x = -3 to x = 2.8 at up to 0.3 m/s; without the
# box they pass x = -1.71 at t = 4.3 s (measured: a run of this file without the box, both planners,
# leader at x = -3 + 0.3 t). The box starts with its centre at (-1.71, 1.29) and moves at (0, -0.3)
# m/s, so its centre crosses the leader's lane (y = 0) at t = 1.29/0.3 = 4.3 s, just when the
# leader would be there: the crossing really happens (test/planner/test_moving_obstacles.py checks
# that the obstacle-free run of the same robots hits the moving box). The box leaves the arena at
# y = -1.5 at t = 10.0 s.
name: moving_box_03
arena: {x: [-3.5, 3.5], y: [-1.5, 1.5]}   # metres: the lab floor of the seed's figures
robots:
  - {id: jetbot1, radius: 0.08, start: [-3.0, 0.0, 0.0], goal: [2.8, 0.0]}
  - {id: jetbot2, radius: 0.08, start: [-3.0, 0.55, 0.0], goal: [2.8, 0.55]}
  - {id: jetbot3, radius: 0.08, start: [-3.0, -0.55, 0.0], goal: [2.8, -0.55]}
obstacles:
  - {name: box, vertices: [[-1.91, 1.09], [-1.51, 1.09], [-1.51, 1.49], [-1.91, 1.49]], velocity: [0.0, -0.3]}
formation: {leader: jetbot1}   # offsets from the goals: jetbot2 (0, 0.55), jetbot3 (0, -0.55)
weights: {goal: 0.35, smooth: 0.45, ref: 0.1, leader: 0.1}   # the seed's normalised w* (section 4.3)
limits: {v_max: 0.3, omega_max: 2.0}                            # m/s, rad/s (JetBot)
d_min: 0.2   # m: two radii (0.16 m) times a safety factor of 1.25 (seed section 3.2.3)
