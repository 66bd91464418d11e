# The paper's simulated field (config/paper.yaml) with bodies similar to the lab's TurtleBot3 Burgers
# (config/lab.yaml): radius 0.105 m / 0.2 = 0.525 m, the same margin and the same capture at contact plus a
# margin, all in the paper's units (lengths / 0.2). config/paper.yaml itself keeps the paper's points, the
# reproduction of its table. docs/bodies.md says what bodies change.
world:
  r_cap: 1.25                 # m; two bodies in contact (1.05 m) plus 0.2 m (the lab's 0.25 m / 0.2)
bodies:
  defender_radius: 0.525      # m; 0.105 m / 0.2
  attacker_radius: 0.525      # m
  margin: 0.1                 # m; 0.02 m / 0.2
