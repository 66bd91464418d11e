# Never commits: circles the disk at 8 r_cap fleeing every defender within 5 r_cap (docs/attackers.md). A
# slower team in an open field cannot force it: a timeout is the honest outcome, a breach the failure.
attacker:
  strategy: orbit
  params: {radius: 8.0, flee: 5.0, keep_out: 5.0}
