"""ROS 2 nodes of formpursuit: one defender node per robot, the attacker node, the shape commander
(``commander_node``), the recorder (``recorder_node``, MCAP), replay and plot-run of recordings
(``replay``, ``plot_run``, sharing ``recording``), and a Python launcher (``launch``).

Nodes only convert messages to arrays (``formpursuit_msgs_py``), call the core (``formpursuit.robot.agent``,
``formpursuit.world.unicycle``, ``formpursuit.world.attacker``) and convert back; no algorithm lives here.
"""
