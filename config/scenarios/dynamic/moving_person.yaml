# A person (a 0.25 m disc) walking head-on through the middle of the formation at 0.5 m/s (issue 12).
# Three robots abreast (line, 0.55 m apart) drive from x = -3 to x = 2.8 at up to 0.3 m/s (leader at
# x = -3 + 0.3 t without the person: a run of this file without it, both planners). The person starts
# at (3.0, 0.0) and walks at (-0.5, 0) m/s along the leader's lane (y = 0): without avoidance they meet
# at t = 6 / 0.8 = 7.5 s at x = -0.75 (test/planner/test_moving_obstacles.py checks that the
# obstacle-free run of the same robots hits the person). The person leaves the arena at x = -3.5 at
# t = 13.5 s; the robots must open a way (or give way) and re-form behind.
name: moving_person
arena: {x: [-3.5, 3.5], y: [-1.5, 1.5]}   # metres: the lab floor of the seed's figures
robots:
  - {id: jetbot1, radius: 0.08, start: [-3.0, 0.0, 0.0], goal: [2.8, 0.0]}
  - {id: jetbot2, radius: 0.08, start: [-3.0, 0.55, 0.0], goal: [2.8, 0.55]}
  - {id: jetbot3, radius: 0.08, start: [-3.0, -0.55, 0.0], goal: [2.8, -0.55]}
obstacles:
  - {name: person, disc: {centre: [3.0, 0.0], radius: 0.25}, velocity: [-0.5, 0.0]}
formation: {leader: jetbot1}   # offsets from the goals: jetbot2 (0, 0.55), jetbot3 (0, -0.55)
weights: {goal: 0.35, smooth: 0.45, ref: 0.1, leader: 0.1}   # the seed's normalised w* (section 4.3)
limits: {v_max: 0.3, omega_max: 2.0}                            # m/s, rad/s (JetBot)
d_min: 0.2   # m: two radii (0.16 m) times a safety factor of 1.25 (seed section 3.2.3)
