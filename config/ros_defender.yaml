# Parameters of formpursuit_nodes.robot.defender_node (paper scale: unicycle bases with the paper's 2 m/s).
# Per-robot values (id, initial_theta) come from the command line or the launcher.
/**:
  ros__parameters:
    team_size: 6
    robot_prefix: "d"
    attacker_robot: "a"
    scenario: "paper"
    policy: "schedule"
    rate_hz: 15.0
    stale_timeout: 0.5
    neighbour_timeout: 0.5
    velocity_tau: 0.05
    stamped_cmd: true
    v_max: 2.0
    omega_max: 4.0
    k_w: 4.0
    allow_reverse: false
    wait_for_start: true
    frame_id: "world"
