# An obstacle put down in front of the leader mid-run (issue 12): a 0.3 x 0.6 m box appears at t = 5 s
# with its near face 0.45 m ahead of where the leader is then.
# Three robots abreast (line, 0.55 m apart) drive from x = -3 to x = 2.8 at up to 0.3 m/s; without the
# box the leader is at x = -3 + 0.3 * 5 = -1.5 at t = 5 s (a run of this file without the box, both
# planners), so the box, x in [-1.05, -0.75] and y in [-0.3, 0.3], stands across the leader's lane
# 1.5 s ahead of it (test/planner/test_moving_obstacles.py checks that the obstacle-free run of the same
# robots hits it after it appears). It stays. The robots must brake or turn at once and go round.
name: appearing_box
arena: {x: [-3.5, 3.5], y: [-1.5, 1.5]}   # metres: the lab floor of the seed's figures
robots:
  - {id: jetbot1, radius: 0.08, start: [-3.0, 0.0, 0.0], goal: [2.8, 0.0]}
  - {id: jetbot2, radius: 0.08, start: [-3.0, 0.55, 0.0], goal: [2.8, 0.55]}
  - {id: jetbot3, radius: 0.08, start: [-3.0, -0.55, 0.0], goal: [2.8, -0.55]}
obstacles:
  - {name: box, vertices: [[-1.05, -0.3], [-0.75, -0.3], [-0.75, 0.3], [-1.05, 0.3]], appears: 5.0}
formation: {leader: jetbot1}   # offsets from the goals: jetbot2 (0, 0.55), jetbot3 (0, -0.55)
weights: {goal: 0.35, smooth: 0.45, ref: 0.1, leader: 0.1}   # the seed's normalised w* (section 4.3)
limits: {v_max: 0.3, omega_max: 2.0}                            # m/s, rad/s (JetBot)
d_min: 0.2   # m: two radii (0.16 m) times a safety factor of 1.25 (seed section 3.2.3)
