# A more evasive attacker: a weaker pull toward the protected disk lets avoidance dominate sooner
# (docs/paper.md, "Why the suite of scenarios": a hand-tuned arc captures 84.5% here).
attacker:
  k_ap: 8.0
