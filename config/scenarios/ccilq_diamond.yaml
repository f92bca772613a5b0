# CCILQ formation benchmark, diamond (seed Fig. 4; §2.4: 4 robots, 92 s to converge in the seed).
# The seed's figure has no coordinates. Interpretation: the diamond of the diamond_* scenarios (side
# 0.55 m, corners 0.389 m from its centre, one corner ahead), facing -x, centred at (2.9, 0.135) at the
# start and (-2.6, 0.135) at the goal; robots keep their corner. No obstacles (seed §6.1); the seed's
# "more distributed spatial arrangement" of the diamond means few robot-robot conflicts.
name: ccilq_diamond
arena: {x: [-3.5, 3.5], y: [-1.5, 1.5]}   # metres: the lab floor of the seed's figures
robots:
  - {id: jetbot1, radius: 0.08, start: [2.511, 0.135, 3.1416], goal: [-2.989, 0.135]}   # front, leader
  - {id: jetbot2, radius: 0.08, start: [2.9, 0.524, 3.1416], goal: [-2.6, 0.524]}
  - {id: jetbot3, radius: 0.08, start: [2.9, -0.254, 3.1416], goal: [-2.6, -0.254]}
  - {id: jetbot4, radius: 0.08, start: [3.289, 0.135, 3.1416], goal: [-2.211, 0.135]}   # rear
formation: {leader: jetbot1}
weights: {goal: 0.35, smooth: 0.45, ref: 0.1, leader: 0.1}   # the seed's normalised w* (§4.3)
limits: {v_max: 0.3, omega_max: 2.0}                            # m/s, rad/s (JetBot)
d_min: 0.2   # m: two radii (0.16 m) times a safety factor of 1.25 (seed §3.2.3)
planner: {kind: ccilq}
