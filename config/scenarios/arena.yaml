# Walls at the field's edge that neither side crosses; the attacker can no longer loop around.
world:
  walls: true
