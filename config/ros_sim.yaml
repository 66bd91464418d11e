# Parameters of sim_bridge.sim_node (paper scale). The simulated lab (TurtleBot3 Burgers under vrpn_mocap)
# is config/ros_lab.yaml, given after this file: formpursuit-launch --config config/lab.yaml
# --params-file config/ros_lab.yaml.
/**:
  ros__parameters:
    robot_prefix: "d"
    team_size: 6
    attacker_robot: "a"
    scenario: "paper"
    physics_rate: 60.0
    pose_rate: 30.0
    publish_clock: false
    base_model: "ideal"       # exact clamped unicycle; "burger"/"waffle_pi": TurtleBot3 (docs/lab_models.md)
    defender_v_max: 2.0
    defender_omega_max: 4.0
    attacker_v_max: 2.5
    attacker_omega_max: 6.0
    cmd_timeout: -1.0         # s; < 0: the base model's own (ideal 0.5 s; TurtleBot3 none, as a real base); 0: none
    stamped_cmd: true
    pose_noise_std: 0.0
    pose_yaw_noise_std: 0.0
    pose_delay: 0.0
    pose_drop_prob: 0.0
    pose_drop_burst: 0.0
    start_delay: 1.0
    ready_timeout: 60.0
    exit_on_end: true
    linger: 1.0
    frame_id: "world"
