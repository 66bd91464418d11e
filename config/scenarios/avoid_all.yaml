# eq. 1 with the push of every defender summed instead of the nearest one's (docs/attackers.md): a team side
# by side pushes as one wall, so the attacker slides along the arc toward its end.
attacker:
  strategy: avoid_all
  params: {weight: 1.0}
