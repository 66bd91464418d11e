"""What runs on each robot's own computer: its defender or attacker node and its safety layer.

- ``defender_node``: one defender (policy, negotiation with its neighbours, ``cmd_vel``);
- ``team_node``: every defender of a team in one process (the paper's laptop), built from ``defender_node``;
- ``attacker_node``: the attacker robot; here, not on the station: it drives a base of its own through its
  own safety layer, as a defender does;
- ``safety_node``: the last gate between the team's command and the base (stale command, e-stop, limits);
- ``robot_node``: ``RobotNode``, the base of the defender and attacker nodes (tick, fresh poses, health,
  final zero command); here rather than in ``kit`` because only robot nodes use it.

Robot code imports the shared plumbing (``formpursuit_nodes.kit``) and the wire contract
(``formpursuit_msgs_py``), never ``station`` or ``launch`` (``tests/ros/test_ros_layering.py``): a robot's
install needs nothing of the operator's station.
"""
