# Spawn variant (docs/attackers.md): the attacker spawns nearer the disk (in a band 6 m wide inside the
# field's edge, so from 4 m of the disk's centre instead of 8 m) while the defenders spawn farther out and
# spread around it (4.5-8 m instead of 2.5-4.5 m), so they are often on the wrong side; the attacker runs
# for the widest gap.
defender:
  spawn_r_min: 4.5
  spawn_r_max: 8.0
attacker:
  spawn_margin: 6.0
  strategy: gap
