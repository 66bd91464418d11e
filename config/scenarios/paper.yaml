# The paper's setting: k_ap = u_a_max (docs/paper.md #1), open field. paper.yaml already holds it.
attacker:
  k_ap: 17.5
