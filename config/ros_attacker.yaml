# Parameters of formpursuit_nodes.robot.attacker_node (paper scale: 2.5 m/s unicycle).
/**:
  ros__parameters:
    robot: "a"
    defender_prefix: "d"
    team_size: 6
    scenario: "paper"
    strategy: ""                # empty: the configuration's attacker.strategy (docs/attackers.md)
    rate_hz: 15.0
    stale_timeout: 0.5
    velocity_tau: 0.05
    stamped_cmd: true
    v_max: 2.5
    omega_max: 6.0
    k_w: 6.0
    allow_reverse: false
    wait_for_start: true
    frame_id: "world"
