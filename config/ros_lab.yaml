# Extra node parameters for the lab: the paper's experiment (Sec. V, docs/paper.md #10), TurtleBot3 robots in a
# 4 m x 5 m arena (config/lab.yaml holds the arena and the lab-scale algorithm). The lab's rosters give this
# file after the per-node files (config/rosters/lab.yaml simulated, config/rosters/lab_real.yaml real):
#   formpursuit-launch --roster config/rosters/lab.yaml
# It holds what is neither a robot's fact (the roster's: base, turn rate, command topic and type, mocap body)
# nor the algorithm's (the configuration's: top speeds 0.1 and 0.15 m/s, the 15 Hz tick): the heading
# controllers' gains and the simulator's models of the Burger's driver and of vrpn_mocap. Sections match the
# launcher's node names (defender, attacker, sim_bridge, referee) in any namespace.
#   Poses: the vrpn_mocap driver (one tracker per robot, named like the robot unless the roster gives its
#   body) publishes /vrpn_mocap/<body>/pose as geometry_msgs/PoseStamped, best effort (sensor-data QoS),
#   frame "world". Each robot node publishes on /<robot>/cmd_vel_team; its safety layer
#   (formpursuit-safety) alone drives the base's topic (a /**/safety section may set cmd_timeout).
#   The pose topic template and the frame are node parameters (pose_topic_template, frame_id); the values
#   below are the defaults, written out for the lab.
/**/defender:
  ros__parameters:
    k_w: 1.5
    pose_topic_template: "/vrpn_mocap/{robot}/pose"
    frame_id: "world"
/**/attacker:
  ros__parameters:
    k_w: 2.5
    pose_topic_template: "/vrpn_mocap/{robot}/pose"
    frame_id: "world"
# Simulated lab: the simulator behaves like TurtleBot3 Burgers under vrpn_mocap (docs/lab_models.md).
/**/sim_bridge:
  ros__parameters:
    # the base model (the roster's 'burger'): turtlebot3_node + OpenCR firmware, 0.01 steps truncated toward
    # zero, the Burger's own limits 0.2108 m/s / 2.635 rad/s, integer wheel speeds at 20 ms ticks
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
    pose_topic_template: "/vrpn_mocap/{robot}/pose"
    frame_id: "world"
