# Lab scale (paper Sec. V): TurtleBot3 robots in a 4 m x 5 m arena under motion capture, commands at 15 Hz,
# defenders v <= 0.1 m/s, attacker v <= 0.15 m/s. Merged over a scenario: load_config("config/lab.yaml").
# Derived from the paper's simulated field by lengths x 0.2 and the defenders' speeds x 0.05 (so times x 4,
# rates x 0.25, accelerations x 0.0125): in the characteristic units of formpursuit.settings.units (length rho_p / 2,
# speed v_d_max, time rho_p / 2 / v_d_max) it is the paper's world, and every policy made there serves it.
# Where it is not (tests/test_scaling.py names each exception; docs/scaling.md says what each one does):
#   world.dt       1/15 s, as the paper's lab commands at 15 Hz (similar would be 4/15 s): finer steps
#   world.field_y  the 4 m x 5 m arena (similar would be 6 m), with walls (as the `arena` scenario)
#   world.r_cap    0.25 m: two Burgers' bodies in contact plus a margin (similar would be 0.2 m, inside them)
#   bodies         the Burgers' 0.105 m (the paper's robots are points)
#   attacker       0.15 m/s as in Sec. V: 1.5 x the defenders' speed, where the simulation has 1.25 x
#                  (similar would be 0.125 m/s)
world:
  timeout_s: 480.0            # s; 120 s x 4
  field_x: 4.0                # m; paper Sec. V arena
  field_y: 5.0                # m
  walls: true                 # the arena has walls
  rho_p: 0.4                  # m; 2 m x 0.2
  r_cap: 0.25                 # m; contact of two Burgers (2 x 0.105 m) plus 0.04 m (docs/bodies.md): not
                              #   similar (1 m x 0.2 would be a capture inside the bodies)
  r_com: 0.8                  # m; 4 m x 0.2
defender:
  u_max: 0.1875               # m/s^2; v_max = u_max / drag = 0.1 m/s
  drag: 1.875                 # 1/s; 7.5 x 0.25
  k_p: 0.75                   # 1/s; 3 x 0.25
  spawn_r_min: 0.5            # m
  spawn_r_max: 0.9            # m
defence:
  last_line_s: 8.0            # s; 2 s x 4
  filter: true                # the collision filter (docs/bodies.md)
  barrier_rate: 1.0           # 1/s; 4 x 0.25
  sense_range: 1.0            # m; 5 m x 0.2
  attacker_filter: walls      # docs/bodies.md
  unicycle_lead: 0.02         # m; 0.1 m x 0.2: each pair keeps 2 x lead more between its lead points (docs/bodies.md)
bodies:                       # TurtleBot3 Burgers: robot_radius 0.105 m (turtlebot3_navigation2, burger)
  defender_radius: 0.105      # m
  attacker_radius: 0.105      # m
  margin: 0.02                # m
attacker:
  u_max: 0.2625               # m/s^2; v_max = u_max / drag = 0.15 m/s (paper Sec. V; not similar, see above)
  drag: 1.75                  # 1/s; 7 x 0.25
  k_ap: 0.2625                # m/s^2; = u_max: full speed when unthreatened, as in the paper scenario
  k_ad: 0.02                  # m^2/s^2; 8 x 0.0025 (k_ad g is an acceleration, g ~ 1/m: speed^2 scale)
  r_safe: 0.2                 # m
  r_avo: 2.0                  # m
  spawn_margin: 0.4           # m
formation:
  zeta_min: 0.06              # m; 0.3 x 0.2. Slots may come closer than two Burgers' bodies (0.14 x 0.18 m)
                              #   only once the ring closes on the attacker, where a capture (0.2 m) comes
                              #   first; 0.25 m keeps a closed ring of 6 wider than r_cap (docs/results.md: lab_variants)
  zeta_max: 0.6               # m
  zeta_init: 0.3              # m
  init_noise: [0.1, 0.1, 0.3, 0.04, 0.2]
rates:
  v_c_max: 0.08               # m/s
  phi_rate_max: 0.375         # rad/s
  zeta_rate_max: 0.05         # m/s
  beta_rate_max: 0.5          # rad/s
negotiation:
  c_neg: 0.375                # 1/s
expert:
  step_s: 0.26666666666666667 # s; 4 x the paper's 1/15 s: the expert's horizon in the paper's time units
