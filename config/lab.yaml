# Lab scale (paper Sec. V, NOTES 10): TurtleBot3 robots in a 4 m x 5 m arena, commands at 15 Hz,
# defenders v <= 0.1 m/s, attacker v <= 0.15 m/s. Merged over a scenario: load_config("config/lab.yaml").
# Derived from the paper scale by lengths x 0.2 and speeds x 0.05 (so times x 4, rates x 0.25,
# accelerations x 0.0125); values marked "chosen" are not from the paper.
# NOT yet validated by a capture run: the baseline "schedule" policy uses fixed distances in metres
# (ScheduleParams: zeta_line 1.6 m, wrap_far 5 m, ...) meant for the paper scale.
world:
  timeout_s: 480.0            # s; 120 s x 4
  field_x: 4.0                # m; paper Sec. V arena
  field_y: 5.0                # m
  walls: true                 # the arena has walls
  rho_p: 0.4                  # m; 2 m x 0.2
  r_cap: 0.2                  # m; 1 m x 0.2
  r_com: 0.8                  # m; 4 m x 0.2
defender:
  u_max: 0.1875               # m/s^2; v_max = u_max / drag = 0.1 m/s
  drag: 1.875                 # 1/s; 7.5 x 0.25
  k_p: 0.75                   # 1/s; 3 x 0.25
  spawn_r_min: 0.5            # m
  spawn_r_max: 0.9            # m
attacker:
  u_max: 0.2625               # m/s^2; v_max = 0.15 m/s
  drag: 1.75                  # 1/s; 7 x 0.25
  k_ap: 0.2625                # m/s^2; = u_max (NOTES 1)
  k_ad: 0.02                  # m^2/s^2; 8 x 0.0025 (k_ad g is an acceleration, g ~ 1/m: speed^2 scale)
  r_safe: 0.2                 # m
  r_avo: 2.0                  # m
  spawn_margin: 0.4           # m
formation:
  zeta_min: 0.25              # m; chosen: a Burger is 0.18 m wide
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
