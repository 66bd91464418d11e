# Parameters of formpursuit_nodes.robot.defender_node (paper scale: unicycle bases with the paper's 2 m/s).
# Per-robot values (id, initial_theta) come from the command line or the launcher.
/**:
  ros__parameters:
    scenario: "paper"
    policy: "schedule"
    stale_timeout: 0.5
    neighbour_timeout: 0.5
    velocity_tau: 0.05
    k_w: 4.0
    allow_reverse: false
    wait_for_start: true
    frame_id: "world"
