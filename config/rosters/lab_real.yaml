# The paper's lab (Sec. V) on real robots: six TurtleBot3 Burgers d0..d5 and the attacker a, tracked by
# vrpn_mocap (one rigid body per robot, named like the robot unless 'body' says otherwise), each base brought
# up in its own namespace so that it takes geometry_msgs/TwistStamped on /<robot>/cmd_vel (TurtleBot3 on
# Jazzy; command_type: Twist for a base that takes Twist). Copy this file for your lab and edit it.
#   formpursuit keys init lab_keys --defenders 6
#   formpursuit-launch --roster config/rosters/lab_real.yaml --keys lab_keys --policy actor
config: ../lab.yaml
params_files: [../ros_lab.yaml]
defaults:
  all: {backend: real, base: burger, command_type: TwistStamped, command_topic: "/{name}/cmd_vel"}
  defender: {omega_max: 1.2}   # rad/s; paper Sec. V (the Burger's own: 2.84)
  attacker: {omega_max: 2.4}   # rad/s; paper Sec. V
robots:
  d0: {role: defender}         # e.g. {role: defender, body: tb3_07} when the mocap body has another name
  d1: {role: defender}
  d2: {role: defender}
  d3: {role: defender}
  d4: {role: defender}
  d5: {role: defender}
  a: {role: attacker}
