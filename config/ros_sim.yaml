# Parameters of sim_bridge.sim_node (paper scale). For TurtleBot3 Burger limits use
# defender_v_max 0.22 / defender_omega_max 2.84 with a lab-scale config (config/lab.yaml).
/**:
  ros__parameters:
    robot_prefix: "d"
    n_defenders: 6
    attacker_robot: "a"
    scenario: "paper"
    physics_rate: 60.0
    pose_rate: 30.0
    publish_clock: false
    defender_v_max: 2.0
    defender_omega_max: 4.0
    attacker_v_max: 2.5
    attacker_omega_max: 6.0
    cmd_timeout: 0.5
    stamped_cmd: true
    pose_noise_std: 0.0
    pose_delay: 0.0
    pose_drop_prob: 0.0
    start_delay: 1.0
    ready_timeout: 60.0
    exit_on_end: true
    linger: 1.0
    frame_id: "world"
