# The paper's team in simulation (Sec. IV): six defenders d0..d5 and the attacker a on the simulator's ideal
# unicycle bases. Top speeds come from the configuration (config/paper.yaml: defender.u_max / defender.drag =
# 2 m/s, the attacker's 2.5 m/s); the tick rate from world.dt (15 Hz). The default of formpursuit-launch.
#   formpursuit-launch --roster config/rosters/paper.yaml --policy actor
defaults:
  all: {backend: sim, base: ideal, command_type: TwistStamped}
  defender: {omega_max: 4.0}   # rad/s
  attacker: {omega_max: 6.0}   # rad/s
robots:
  d0: {role: defender}
  d1: {role: defender}
  d2: {role: defender}
  d3: {role: defender}
  d4: {role: defender}
  d5: {role: defender}
  a: {role: attacker}
