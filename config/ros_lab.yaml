# Extra node parameters for the lab: the paper's experiment (Sec. V, NOTES 10), TurtleBot3 robots in a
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
/**/sim_bridge:
  ros__parameters:
    defender_v_max: 0.1
    defender_omega_max: 1.2
    attacker_v_max: 0.15
    attacker_omega_max: 2.4
/**/referee:
  ros__parameters:
    stamped_cmd: true
    pose_topic_template: "/vrpn_mocap/{robot}/pose"
    command_topic_template: "/{robot}/cmd_vel"
    frame_id: "world"
