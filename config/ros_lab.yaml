# Extra node parameters for the lab (TurtleBot3 limits of the paper's experiment, Sec. V), given after the
# per-node files: formpursuit-launch --config config/lab.yaml --params-file config/ros_lab.yaml
# Sections match the launcher's node names (defender, attacker, sim_bridge) in any namespace.
/**/defender:
  ros__parameters:
    v_max: 0.1                # m/s; paper Sec. V (Burger: 0.22)
    omega_max: 1.2            # rad/s; paper Sec. V (Burger: 2.84)
    k_w: 1.5
/**/attacker:
  ros__parameters:
    v_max: 0.15               # m/s; paper Sec. V
    omega_max: 2.4            # rad/s; paper Sec. V
    k_w: 2.5
/**/sim_bridge:
  ros__parameters:
    defender_v_max: 0.1
    defender_omega_max: 1.2
    attacker_v_max: 0.15
    attacker_omega_max: 2.4
