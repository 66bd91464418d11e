"""ROS 2 nodes of formpursuit: one defender node per robot, the attacker node, the shape commander
(``commander_node``), the referee of real runs (``referee_node``), the recorder (``recorder_node``, MCAP),
replay and plot-run of recordings (``replay``, ``plot_run``, sharing ``recording``), and a Python launcher
(``launch``) with the harness that starts, isolates and stops processes (``processes``, also used by the
tests).  The robot nodes share one life cycle (``lifecycle``: clock, episode status, fresh poses, final
zero command); ``common`` holds parameters, executors and the spin loop.

Nodes only convert messages to arrays (``formpursuit_msgs_py``), call the core (``formpursuit.robot.agent``,
``formpursuit.world.unicycle``, ``formpursuit.world.attacker``, ``formpursuit.policies.commanded``,
``formpursuit.sim.referee``) and convert back; no algorithm lives here.
"""
