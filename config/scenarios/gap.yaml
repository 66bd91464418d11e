# Heads for the widest angular gap of the defence as the attacker sees it, at top speed (docs/attackers.md).
attacker:
  strategy: gap
  params: {max_turn: 80.0, straightness: 0.3, candidates: 33, final: 1.5}
