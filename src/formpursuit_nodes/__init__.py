"""ROS 2 nodes of formpursuit: one defender node per robot, the attacker node, and a Python launcher.

Nodes only convert messages to arrays (``formpursuit_msgs_py``), call the core (``formpursuit.agent``,
``formpursuit.unicycle``, ``formpursuit.attacker``) and convert back; no algorithm lives here.
"""
