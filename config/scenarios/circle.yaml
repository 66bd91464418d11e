# Circles the disk at 9 r_cap, commits when the straight run is open or after 10-40 s (docs/attackers.md).
attacker:
  strategy: circle
  params: {radius: 9.0, flee: 4.0, margin: 1.0, commit_min: 20.0, commit_max: 80.0}
