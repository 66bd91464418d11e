# The lab of config/lab.yaml driven at the TurtleBot3 Burger's own top speed: defenders 0.22 m/s (and the
# attacker 1.5 x faster, 0.33 m/s, as in the paper's Sec. V ratio), every other speed, rate and gain scaled
# with it (x 2.2, accelerations x 4.84), lengths unchanged. So, in the characteristic units of
# formpursuit.settings.units, it is config/lab.yaml's world except for its time step: commands stay at 15 Hz, which
# is 0.073 time units here (0.033 in config/lab.yaml, 0.133 in the paper's field).
# Turn rates are the roster's: the Burger turns at up to 2.84 rad/s (config/rosters/lab.yaml holds 1.2/2.4).
world:
  timeout_s: 218.18181818181819  # s; 480 s / 2.2
  field_x: 4.0                # m; paper Sec. V arena
  field_y: 5.0                # m
  walls: true                 # the arena has walls
  rho_p: 0.4                  # m; 2 m x 0.2
  r_cap: 0.25                 # m; as config/lab.yaml: two Burgers in contact plus 0.04 m (docs/bodies.md)
  r_com: 0.8                  # m; 4 m x 0.2
defender:
  u_max: 0.9075               # m/s^2; v_max = u_max / drag = 0.22 m/s (the Burger's top speed)
  drag: 4.125                 # 1/s; 1.875 x 2.2
  k_p: 1.65                   # 1/s; 0.75 x 2.2
  spawn_r_min: 0.5            # m
  spawn_r_max: 0.9            # m
defence:
  last_line_s: 3.6363636363636362  # s; 8 s / 2.2
  filter: true                # the collision filter (docs/bodies.md)
  barrier_rate: 2.2           # 1/s; 1.0 x 2.2
  sense_range: 1.0            # m
  attacker_filter: walls
  unicycle_lead: 0.02         # m
bodies:                       # TurtleBot3 Burgers, as config/lab.yaml
  defender_radius: 0.105      # m
  attacker_radius: 0.105      # m
  margin: 0.02                # m
attacker:
  u_max: 1.2705               # m/s^2; v_max = 0.33 m/s, 1.5 x the defenders' as in Sec. V
  drag: 3.85                  # 1/s; 1.75 x 2.2
  k_ap: 1.2705                # m/s^2; = u_max
  k_ad: 0.0968                # m^2/s^2; 0.02 x 2.2^2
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
  v_c_max: 0.176              # m/s; x 2.2
  phi_rate_max: 0.825         # rad/s; x 2.2
  zeta_rate_max: 0.11         # m/s; x 2.2
  beta_rate_max: 1.1          # rad/s; x 2.2
negotiation:
  c_neg: 0.825                # 1/s; x 2.2
expert:
  step_s: 0.12121212121212122 # s; the paper's 1/15 s in this world's time unit (0.2 m / 0.22 m/s)
