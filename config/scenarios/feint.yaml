# Runs at 40 deg to one side of the disk, cuts 35 deg to the other, then runs for the widest gap
# (docs/attackers.md).
attacker:
  strategy: feint
  params: {angle: 40.0, switch_min: 6.0, switch_max: 9.0, spook: 5.0, cut: 35.0, cut_time: 4.0}
