# Parameters of formpursuit_nodes.robot.attacker_node (paper scale: 2.5 m/s unicycle).
/**:
  ros__parameters:
    scenario: "paper"
    strategy: ""                # empty: the configuration's attacker.strategy (docs/attackers.md)
    stale_timeout: 0.5
    velocity_tau: 0.05
    k_w: 6.0
    allow_reverse: false
    wait_for_start: true
    frame_id: "world"
