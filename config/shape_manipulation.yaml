# Shape-manipulation experiment (paper Sec. V, "Shape Manipulation Experiment"): one central node sends the
# same shape-rate command to every defender; the arc rotates, deforms and scales. Rates are
# [p_cx', p_cy', phi', zeta', beta'] in [m/s, m/s, rad/s, m/s, rad/s], at lab scale (config/lab.yaml:
# |rate| <= a_max = [0.08, 0.08, 0.375, 0.05, 0.5]; zeta stays in [0.25, 0.6] m). Values are chosen, not
# from the paper (its Fig. 7 is missing). Run on the lab scale:
#   formpursuit-launch --roster config/rosters/lab.yaml --attacker parked \
#       --commander config/shape_manipulation.yaml --timeout 80
# The commander starts when the episode runs; before and after the script it sends zero rates.
rate_hz: 15.0
segments:
  - {name: assemble, duration: 10.0, rates: [0.0, 0.0, 0.0, 0.0, 0.0]}     # negotiate, form the arc
  - {name: rotate_ccw, duration: 8.0, rates: [0.0, 0.0, 0.2, 0.0, 0.0]}    # +1.6 rad
  - {name: rotate_cw, duration: 8.0, rates: [0.0, 0.0, -0.2, 0.0, 0.0]}    # back
  - {name: bend, duration: 8.0, rates: [0.0, 0.0, 0.0, 0.0, -0.3]}         # beta -2.4 rad: encircling arc
  - {name: straighten, duration: 8.0, rates: [0.0, 0.0, 0.0, 0.0, 0.3]}
  - {name: grow, duration: 6.0, rates: [0.0, 0.0, 0.0, 0.04, 0.0]}         # zeta +0.24 m
  - {name: shrink, duration: 6.0, rates: [0.0, 0.0, 0.0, -0.04, 0.0]}
  - {name: translate, duration: 6.0, rates: [0.05, 0.0, 0.0, 0.0, 0.0]}    # centre +0.3 m in x
  - {name: hold, duration: 4.0, rates: [0.0, 0.0, 0.0, 0.0, 0.0]}
