# formpursuit configuration: the paper's Table I plus every value the paper leaves open.
# Every key is required in this base file; scenario files and --set override single keys.
# "paper" marks a value from the paper (Table I or text); "docs/paper.md #n" marks a correction or default
# explained in item n of that file; "chosen" marks a value the paper leaves open, with the reason.

world:
  dt: 0.0666666666666666667   # s; paper Sec. V: commands at 15 Hz; also the MPC step length (docs/paper.md #5)
  timeout_s: 120.0            # s; not in the paper (docs/paper.md #11); reported with every result
  field_x: 20.0               # m; paper Sec. IV: field 20 m x 30 m, protected area at its centre
  field_y: 30.0               # m
  walls: false                # chosen: open field, the field only bounds where robots spawn ("arena" sets true)
  rho_p: 2.0                  # m; paper Table I: protected-disk radius (centre p_p at the origin)
  r_cap: 1.0                  # m; paper Table I: capture distance
  r_com: 4.0                  # m; paper Table I: communication range

defender:
  u_max: 15.0                 # m/s^2; paper Table I
  drag: 7.5                   # 1/s; paper Table I (C_d), so v_max = 2 m/s
  k_p: 3.0                    # 1/s; chosen: position gain of the tracking law (docs/paper.md #3), settles in ~1 s
  spawn_r_min: 2.5            # m; chosen: "defenders randomly placed near the protection zone" (Sec. IV):
  spawn_r_max: 4.5            # m;   uniform in the annulus [r_min, r_max] around p_p

defence:
  last_line_s: 2.0            # s; not in the paper (docs/paper.md #13): once the attacker's straight run would
                              #   reach the disk within this, one defender leaves its slot to meet it; 0 = off
  filter: true                # chosen: the collision filter (docs/bodies.md) on wherever robots have bodies;
                              #   with the paper's points (below) it has nothing to act on
  barrier_rate: 4.0           # 1/s; chosen: a gap may close at most at this rate times its size (2 / T)
  sense_range: 5.0            # m; chosen: bodies within this enter a robot's filter (5 r_cap)
  attacker_filter: walls      # chosen: the simulated attacker's own filter keeps it inside the walls (a
                              #   capture comes before it could touch a defender; "bodies": it dodges them too)
  unicycle_lead: 0.1          # m; chosen: a unicycle robot is filtered this far ahead of its axle (0.1 r_cap)

bodies:                       # not in the paper, whose robots are points (docs/bodies.md)
  defender_radius: 0.0        # m; 0: points, the paper's reproduction (config/bodies.yaml: lab-like bodies)
  attacker_radius: 0.0        # m
  margin: 0.0                 # m; clearance kept beyond contact (spawns, the filter)
  footprint: []               # m; a defender's footprint polygon in its own frame, where one is known

attacker:
  u_max: 17.5                 # m/s^2; paper Table I
  drag: 7.0                   # 1/s; paper Table I (C_a), so v_max = 2.5 m/s
  k_ap: 17.5                  # m/s^2; not in the paper; docs/paper.md #1: k_ap = u_a_max, full speed when unthreatened
  k_ad: 8.0                   # paper Table I
  r_safe: 1.0                 # m; paper Table I (r_ad^safe)
  r_avo: 10.0                 # m; paper Table I (r_ad^avo)
  spawn_margin: 2.0           # m; chosen: "attacker randomly generated close to the boundary": uniform in the
                              #   band of this width inside the field's edge
  strategy: eq1               # docs/attackers.md: the paper's eq. 1 (docs/paper.md #1); a registered name,
                              #   module:Class or path/to/file.py:Class
  params: {}                  # the strategy's own parameters (eq1 has none: its numbers are the keys above)

formation:
  zeta_min: 0.3               # m; chosen: closest spacing of neighbouring slots (robots are ~0.2 m wide at lab scale)
  zeta_max: 3.0               # m; chosen: widest spacing (neighbours stay well inside r_com = 4 m)
  beta_max: 6.2831853071795865  # rad; chosen: |beta| <= 2 pi; a closed ring of n robots is beta = -2 pi (n-1)/n
  zeta_init: 1.5              # m; chosen: initial spacing estimate
  init_noise: [0.5, 0.5, 0.3, 0.2, 0.2]  # chosen: std of each defender's initial estimate of
                              #   [p_cx, p_cy, phi, zeta, beta] around the common guess (docs/paper.md #10: estimates
                              #   start scattered and converge by negotiation)

rates:                        # a_min = -a_max, a_max: bounds of the shape-rate actions (docs/paper.md #5)
  v_c_max: 1.6                # m/s; chosen: per-axis |p_c'| bound, below v_d_max = 2 m/s so robots keep up
  phi_rate_max: 1.5           # rad/s; chosen: slots 4 m from p_c move at 6 m/s at 1.5 rad/s: kept lower would
                              #   not let the arc follow an attacker that passes close by
  zeta_rate_max: 1.0          # m/s; chosen
  beta_rate_max: 2.0          # rad/s; chosen: a full wrap (-5.2 rad for n = 6) in ~2.6 s

negotiation:
  c_neg: 1.5                  # 1/s; not in the paper (docs/paper.md #4); stable while c_neg * dt * (n - 1) < 1 (n <= 10)

expert:
  n_p: 5                      # paper Table I: prediction steps
  n_c: 2                      # paper Table I: control steps (the last rate is held afterwards)
  particles: 5                # paper Sec. IV: samples per generation
  iterations: 5               # paper Sec. IV: PSO iterations
  c1: 0.1                     # paper Table I
  c2: 0.1                     # paper Table I
  inertia: 0.65               # not in the paper (docs/paper.md #5); tuned with the weights below
  init_velocity_frac: 0.25    # chosen: initial particle velocities uniform in +-frac * (a_max - a_min)
  init_sigma_frac: 0.2        # chosen: std of the Gaussian particles around a seed guess, as frac of a_max
  capture_model: speed_ratio  # docs/paper.md #6: "speed_ratio" (interception cone that accounts for v_d/v_a, better
                              #   founded) or "capture_disk" (half-width asin(r_cap / r))
  k_cap: 0.035                # cost weights (docs/paper.md #6, not in the paper): capture angle [rad^2]
  k_pro: 8.64                 #   uncovered protected angle [rad^2]
  k_dis: 0.0112               #   mean defender-attacker distance, in units of r_cap, squared
  k_ali: 1.37                 #   alignment phi - phi_da [rad^2]
  k_ene: 0.0121               #   energy |a / a_max|^2 (rates normalised by cfg.rates.a_max)
                              #   k_dis multiplies (distance / r_cap)^2, so every weight is scale-free
  step_s: 0.0                 # s; 0 = world.dt (docs/paper.md #5: the step length is the decision period)
  # How the weights and inertia were chosen (paper scenario, 6 defenders, timeout 120 s, 5 x 5 PSO):
  #   bench/bench_pso.py --search 40 --episodes 100 (seed 0; log-uniform weights, inertia in [0.5, 1],
  #   either capture model) then one-at-a-time x0.5 / x2 steps around the best; held-out check with
  #   --tune --episodes 200 --seed 1:  these values 0.955 success, mean capture time 9.6 s (4.5% breach);
  #   the first guess (k_cap 1, k_pro 4, k_dis 0.05, k_ali 0.5, k_ene 0.01, inertia 0.7) 0.595, 6.4 s.
  #   Sensitive to k_dis / k_cap: halving it 0.41-0.48, doubling it 0.79-0.93 (seed 0); a large k_ali
  #   keeps phi on the attacker.  k_pro barely matters with speed_ratio: the six wide cones nearly
  #   always cover the protected window, so phi_pro is ~0 (capture_disk with these weights: 0.63, seed 0).

# The shipped actor (src/formpursuit/shipped/actor.npz, model.npz = runs/train_v5b/{actor,model}.npz) was trained by
#   formpursuit train --out runs/train_v5b --seed 0 --set train.steps=18000 --set train.actor_updates=40
#     --set train.model_updates=10 --set train.actor_minibatch=128
#     --set "train.scenarios=[paper,evasive,cautious,arena]" --set "train.team_sizes=[5,6,8]"
#     --set train.parallel_episodes=48
#     --set "train.validate_scenarios=[paper,evasive,cautious,arena]" --set "train.validate_defenders=[4,5,8,10]"
#     --set train.validate_every=500 --set train.validate_episodes=300 --set train.lr_actor_final=0.1
#     --set train.actor_ema=0.999 --set train.validate_select=min
#     --set "train.validate_select_parts=[paper_n6,evasive_n6,arena_n6,paper_n5,paper_n8]"
#     --set train.actor_drives=0.5
#   formpursuit select runs/train_v5b --episodes 2000 --top 8      (kept step 13500, min over the parts 0.999)
#   (2224 s of training beside another run on the second core, one thread, + 79 s of select).  Measured with
#   `formpursuit evaluate --policy actor --episodes 1000 --seed 0` (timeout 120 s), success / mean capture time:
#   paper 1.000 / 5.44 s, evasive 1.000 / 7.10 s, cautious 1.000 / 8.35 s, arena 1.000 / 5.43 s;
#   paper with 4 / 5 / 8 / 10 defenders 0.908 / 0.999 / 0.998 / 0.984.  The same with the expert driving every
#   episode (actor_drives 0), 9000 steps, mean score (shipped before): 0.972 / 6.84 s, 0.956, 0.959, 0.977;
#   0.838 / 0.952 / 0.964 / 0.902.
train:                        # imitation learning (Section III-C); `formpursuit train`
  defenders: 6                # paper Sec. IV: trained with 6 defenders
  parallel_episodes: 32       # chosen: episodes stepped together (batched); finished ones restart at once
  steps: 3000                 # chosen: execution steps of the whole batch
  train_every: 10             # paper Sec. IV: both networks trained every 10 execution steps
  minibatch: 16               # paper Sec. IV
  actor_minibatch: 0          # chosen: the actor's mini-batch; 0 uses `minibatch` (the paper's 16)
  model_updates: 64           # chosen: model gradient steps per round (~1 ms each). With 32 episodes a round
                              #   brings 320 transitions: 10 updates reach 5% on all 4 numbers only after 5120
                              #   transitions, 64 after 960-1600 (seeds 0-3; target <= 2000). The shipped
                              #   actor was trained with 10 (docs/training.md)
  actor_updates: 10           # chosen: gradient steps of the actor per round
  lr_model: 0.01              # paper Table I (alpha_m; docs/paper.md #7: the text swaps the names)
  lr_actor: 0.001             # paper Table I (alpha_pi)
  model_init_error: 0.3       # chosen: the model's 4 numbers start off by up to +-30%
  buffer_capacity: 200000     # chosen: samples kept by each replay buffer
  augment: 32                 # chosen: virtual (theta, s_a) problems solved by PSO per round (data augmentation)
  checkpoint_every: 500       # execution steps between checkpoints
  fc_compare: true            # also train a fully connected model on the same stream (Fig. 4a comparison)
  actor_input: raw            # paper: (theta, s_a), 9 numbers; "phi_sincos" feeds phi as (cos, sin);
                              #   "phi_sincos_n" that plus the team size n (the actor may adapt to n)
  actor_hidden: [18, 18]      # paper Sec. IV: two hidden layers of 18 (tanh)
  teacher: expert             # paper: the actor imitates the PSO expert; any registered shape policy
                              #   (e.g. schedule) instead drives the episodes and labels every step (needs
                              #   augment: 0; the online model still learns the attacker from the stream)
  validate_every: 250         # chosen: the actor's quality wanders between rounds (measured: 0.966 after 3000
                              #   steps, 0.914 after 6000); keep the best on validation episodes
  validate_episodes: 200      # chosen: episodes per validation part (~1 s of numpy each)
  validate_scenarios: []      # chosen: [] validates on the run's configuration only; a list of scenarios
                              #   (config/scenarios) validates on each, with `defenders`
  validate_defenders: []      # chosen: further team sizes validated on the first validation scenario;
                              #   the kept actor has the best validate_select score (ties: time)
  scenarios: []               # chosen: [] trains against the run's attacker; a list of scenarios splits the
                              #   batch into groups, each with its own expert and online model (one actor)
  team_sizes: []              # chosen: [] trains with `defenders`; a list makes a group per (scenario, size)
  actor_ema: 0.0              # chosen: > 0 validates and exports a moving average of the actor's weights
                              #   (decay per update); 0 the latest weights
  lr_actor_final: 1.0         # chosen: actor learning rate decays linearly to lr_actor * this (1: constant)
  actor_drives: 0.0           # chosen: fraction of episode slots the actor drives while PSO labels every step
                              #   (DAgger-style: the actor meets its own mistakes); 0 = the paper, PSO drives
  mirror_augment: false       # chosen: mirror each actor sample about x, y, both or neither (the expert's
                              #   problem is symmetric under both mirrors); false = the paper's samples only
  validate_select: mean       # chosen: "mean" or "min" success over the parts below picks actor.npz
  validate_select_parts: []   # chosen: labels <scenario>_n<size> of the validation parts scored ([] = all)

resilience:                   # faults and their defence in the batched simulator (docs/security.md); these
                              #   defaults are the paper's honest team
  trim_f: 0                   # W-MSR F of eq. 3: the F most extreme neighbour values per component and side
                              #   are left out (0: eq. 3)
  rogue: -1                   # index of a defender that broadcasts adversarial estimates (-1: none)
  dropout: -1                 # index of a defender that dies (stops and falls silent) (-1: none)
  dropout_time_s: 0.0         # s; when it dies
  reform: true                # the others re-form with n-1 slots (rank among the alive ids) after the timeout
  membership_timeout_s: 1.0   # s; silence after which a defender leaves the team (as the nodes' membership_timeout)
