# The paper's lab (Sec. V) in simulation: six TurtleBot3 Burgers d0..d5 and the attacker a in the 4 m x 5 m
# arena, with the simulator's models of the Burger's base and of vrpn_mocap (docs/lab_models.md). Top speeds
# come from config/lab.yaml (defenders 0.1 m/s, attacker 0.15 m/s); turn rates are the paper's.
#   formpursuit-launch --roster config/rosters/lab.yaml --policy actor
config: ../lab.yaml
params_files: [../ros_lab.yaml]
defaults:
  all: {backend: sim, base: burger, command_type: TwistStamped}
  defender: {omega_max: 1.2}   # rad/s; paper Sec. V (the Burger's own: 2.84)
  attacker: {omega_max: 2.4}   # rad/s; paper Sec. V
robots:
  d0: {role: defender}
  d1: {role: defender}
  d2: {role: defender}
  d3: {role: defender}
  d4: {role: defender}
  d5: {role: defender}
  a: {role: attacker}
