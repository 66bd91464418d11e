# A small MPC of the attacker's own: 17 headings, 4 s ahead, the defenders predicted at constant velocity
# (docs/attackers.md).
attacker:
  strategy: mpc
  params: {candidates: 17, max_turn: 90.0, horizon: 8, step: 1.0, safe: 3.0, danger: 4.0}
