"""What runs on each robot's own computer: its defender or attacker node and its safety layer.

- ``defender_node``: one defender (policy, negotiation with its neighbours, ``cmd_vel``);
- ``team_node``: every defender of a team in one process (the paper's laptop), built from ``defender_node``;
- ``attacker_node``: the attacker robot (a robot like the defenders: mocap in, its own base out);
- ``safety_node``: the last gate between the team's command and the base (stale command, e-stop, limits).

Robot code imports the shared plumbing (``formpursuit_nodes.kit``) and the wire contract
(``formpursuit_msgs_py``), never ``station`` or ``launch`` (``tests/ros/test_ros_layering.py``): a robot's
install needs nothing of the operator's station.
"""
