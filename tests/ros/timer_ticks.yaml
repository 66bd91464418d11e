# Defenders and the attacker tick on their timers alone (test_nodes_capture's "timer-ticks" case).
/**/defender:
  ros__parameters:
    tick_on_pose: false
/**/attacker:
  ros__parameters:
    tick_on_pose: false
