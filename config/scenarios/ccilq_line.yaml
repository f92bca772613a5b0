# CCILQ formation benchmark, line (seed §2.4: "Line (2 robots)", 8 s to converge in the seed).
# The seed gives no coordinates for its CCILQ figures. Interpretation, in the style of the other
# scenario files: the two front robots of the seed's triangle (scenario 4), abreast 0.55 m apart,
# starting at x = 3 facing -x and keeping the line to goals 5.5 m further at x = -2.5. No obstacles
# (the seed's CCILQ runs had none: §6.1).
name: ccilq_line
arena: {x: [-3.5, 3.5], y: [-1.5, 1.5]}   # metres: the lab floor of the seed's figures
robots:
  - {id: jetbot1, radius: 0.08, start: [3.0, 0.41, 3.1416], goal: [-2.5, 0.41]}
  - {id: jetbot2, radius: 0.08, start: [3.0, -0.14, 3.1416], goal: [-2.5, -0.14]}
formation: {leader: jetbot1}   # offset r_lf (0, -0.55) from the goals
weights: {goal: 0.35, smooth: 0.45, ref: 0.1, leader: 0.1}   # the seed's normalised w* (§4.3)
limits: {v_max: 0.3, omega_max: 2.0}                            # m/s, rad/s (JetBot)
d_min: 0.2   # m: two radii (0.16 m) times a safety factor of 1.25 (seed §3.2.3)
planner: {kind: ccilq}
