# A cautious attacker: pull 5 against avoidance 8; head-on herding fails (docs/paper.md, "Why the suite of scenarios": a hand-tuned arc 0%).
attacker:
  k_ap: 5.0
