# CCILQ formation benchmark, square (seed Fig. 5; §2.4: 4 robots, 110 s to converge in the seed, the
# slowest case because "there are significantly more potential collision points, because of the
# initial and goal positions").
# The seed's figure has no coordinates. Interpretation: a square of side 0.55 m facing -x, from x in
# [2.725, 3.275] to x in [-2.775, -2.225], y in [-0.14, 0.41] (the rows of the seed's triangle), in which
# every robot swaps sides (top <-> bottom): the two front robots' paths cross, and so do the two rear
# robots', and the formation offsets (taken from the goals) ask for the swap from the start. No
# obstacles (seed §6.1).
name: ccilq_square
arena: {x: [-3.5, 3.5], y: [-1.5, 1.5]}   # metres: the lab floor of the seed's figures
robots:
  - {id: jetbot1, radius: 0.08, start: [2.725, 0.41, 3.1416], goal: [-2.775, -0.14]}   # front top, leader
  - {id: jetbot2, radius: 0.08, start: [2.725, -0.14, 3.1416], goal: [-2.775, 0.41]}   # front bottom
  - {id: jetbot3, radius: 0.08, start: [3.275, 0.41, 3.1416], goal: [-2.225, -0.14]}   # rear top
  - {id: jetbot4, radius: 0.08, start: [3.275, -0.14, 3.1416], goal: [-2.225, 0.41]}   # rear bottom
formation: {leader: jetbot1}
weights: {goal: 0.35, smooth: 0.45, ref: 0.1, leader: 0.1}   # the seed's normalised w* (§4.3)
limits: {v_max: 0.3, omega_max: 2.0}                            # m/s, rad/s (JetBot)
d_min: 0.2   # m: two radii (0.16 m) times a safety factor of 1.25 (seed §3.2.3)
planner: {kind: ccilq}
