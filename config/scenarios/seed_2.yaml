# Seed scenario 2 (§4.1, Fig. 7): a single robot, three obstacles.
# Obstacles: the seed's L, b matrices (§4.1) are garbled (b printed as a 4x2 matrix with misplaced
# signs). Read as axis-aligned boxes: obstacle 0 is x in [1, 2], y in [-0.4, 0.6]; obstacle 1 is
# x in [-2, -1], y in [-0.95, 0]; obstacle 2 is x in [-2, -1], y in [0.3, 1.2], leaving a 0.3 m
# narrow passage at 0 < y < 0.3 between obstacles 1 and 2.
name: seed_2
arena: {x: [-3.5, 3.5], y: [-1.5, 1.5]}   # metres: the lab floor of the seed's figures
robots:
  - {id: jetbot1, radius: 0.08, start: [3.0, 0.41, 3.1416], goal: [-3.0, 0.41]}
obstacles:
  # In the seed's own half-plane form, interior {p : L p <= b}. The seed prints b as a 4x2 matrix
  # whose non-zero entries are the negated offsets (its eq. 12 writes the outside as l.x + b > 0);
  # read row by row and negated, they give exactly these boxes (same as seed_4.yaml's vertices).
  - {name: obstacle_0, L: [[1, 0], [0, 1], [0, -1], [-1, 0]], b: [2.0, 0.6, 0.4, -1.0]}
  - {name: obstacle_1, L: [[1, 0], [0, 1], [0, -1], [-1, 0]], b: [-1.0, 0.0, 0.95, 2.0]}
  - {name: obstacle_2, L: [[1, 0], [0, 1], [0, -1], [-1, 0]], b: [-1.0, 1.2, -0.3, 2.0]}
formation: {leader: jetbot1}
weights: {goal: 0.35, smooth: 0.45, ref: 0.1, leader: 0.1}   # the seed's normalised w* (§4.3)
limits: {v_max: 0.3, omega_max: 2.0}                            # m/s, rad/s (JetBot)
d_min: 0.2   # m: two radii (0.16 m) times a safety factor of 1.25 (seed §3.2.3)
