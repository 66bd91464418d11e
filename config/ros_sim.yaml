# Parameters of sim_bridge.sim_node (paper scale). The simulated lab (TurtleBot3 Burgers under vrpn_mocap)
# is config/ros_lab.yaml, given after this file by the lab's roster: formpursuit-launch --roster
# config/rosters/lab.yaml. Every robot's base model, limits and topics come from the roster.
/**:
  ros__parameters:
    scenario: "paper"
    physics_rate: 60.0
    pose_rate: 30.0
    publish_clock: false
    cmd_timeout: -1.0         # s; < 0: the base model's own (ideal 0.5 s; TurtleBot3 none, as a real base); 0: none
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
