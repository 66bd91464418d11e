# Extra node parameters for the lab: the paper's experiment (Sec. V, docs/paper.md #10), TurtleBot3 robots in a
# 4 m x 5 m arena (config/lab.yaml holds the arena and the lab-scale algorithm), commands at 15 Hz, defenders
# v <= 0.1 m/s and omega <= 1.2 rad/s, attacker v <= 0.15 m/s and omega <= 2.4 rad/s. Given after the
# per-node files. Sections match the launcher's node names (defender, attacker, sim_bridge, referee) in any
# namespace.
#
# Simulated lab:  formpursuit-launch --config config/lab.yaml --params-file config/ros_lab.yaml
# Real robots:    formpursuit-launch --real --config config/lab.yaml --params-file config/ros_lab.yaml
#   Poses: the vrpn_mocap driver (one tracker per robot, named d0..d{N-1} and a) publishes
#   /vrpn_mocap/<robot>/pose as geometry_msgs/PoseStamped, best effort (sensor-data QoS), frame "world".
#   Commands: each TurtleBot3 (ROS 2 Jazzy) listens on /<robot>/cmd_vel as geometry_msgs/TwistStamped
#   (bring each base up in namespace /<robot>); set stamped_cmd: false for bases that take Twist.
#   command_topic_template below is the BASE's topic: the launcher makes each robot node publish on
#   /<robot>/cmd_vel_team and runs the robot's safety layer (formpursuit-safety), which alone drives
#   /<robot>/cmd_vel, with the v_max/omega_max given here (a /**/safety section may set cmd_timeout).
#   Both topic templates and the frame are node parameters (pose_topic_template, command_topic_template,
#   frame_id); the values below are the defaults, written out for the lab.
/**/defender:
  ros__parameters:
    v_max: 0.1                # m/s; paper Sec. V (Burger: 0.22)
    omega_max: 1.2            # rad/s; paper Sec. V (Burger: 2.84)
    k_w: 1.5
    stamped_cmd: true
    pose_topic_template: "/vrpn_mocap/{robot}/pose"
    command_topic_template: "/{robot}/cmd_vel"
    frame_id: "world"
/**/attacker:
  ros__parameters:
    v_max: 0.15               # m/s; paper Sec. V
    omega_max: 2.4            # rad/s; paper Sec. V
    k_w: 2.5
    stamped_cmd: true
    pose_topic_template: "/vrpn_mocap/{robot}/pose"
    command_topic_template: "/{robot}/cmd_vel"
    frame_id: "world"
# Simulated lab: the simulator behaves like TurtleBot3 Burgers under vrpn_mocap (docs/lab_models.md).
/**/sim_bridge:
  ros__parameters:
    base_model: "burger"      # turtlebot3_node + OpenCR firmware: 0.01 steps truncated toward zero, the
                              # Burger's own limits 0.2108 m/s / 2.635 rad/s, integer wheel speeds at 20 ms ticks
    defender_v_max: 0.1       # commanded limits (paper Sec. V): the robot nodes clamp to them, the base
    defender_omega_max: 1.2   # does not; the simulator logs a command beyond them
    attacker_v_max: 0.15
    attacker_omega_max: 2.4
    cmd_timeout: 0.0          # none: a real base keeps driving its last command
    cmd_resolution_v: 0.01    # m/s; turtlebot3_node writes int32(v * 100)
    cmd_resolution_omega: 0.01  # rad/s
    cmd_latency: 0.02         # s; chosen: Wi-Fi DDS hop + driver + USB (the 20 ms firmware tick is extra)
    accel_v: 0.0              # none: the firmware does not ramp and motors.profile_acceleration is 0
    accel_omega: 0.0
    physics_rate: 200.0       # Hz; each mocap frame also brings the robots to its own instant
    pose_rate: 100.0          # Hz; vrpn_mocap's default update_freq
    pose_noise_std: 0.002     # m; chosen (a calibrated optical system is sub-mm; 2 mm is conservative)
    pose_yaw_noise_std: 0.005 # rad; chosen (~0.3 deg)
    pose_drop_prob: 0.01      # chosen: 1 % of pose messages lost (occlusion, best-effort Wi-Fi)
    pose_drop_burst: 3.0      # frames; chosen: losses come in runs of 3 frames (30 ms) on average
    noise_seed: 0
/**/referee:
  ros__parameters:
    stamped_cmd: true
    pose_topic_template: "/vrpn_mocap/{robot}/pose"
    command_topic_template: "/{robot}/cmd_vel"
    frame_id: "world"
