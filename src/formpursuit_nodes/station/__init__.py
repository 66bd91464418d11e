"""What runs off the robots, on the operator's station (or any computer of the lab's network).

- ``referee_node``: decides a real run's episode from mocap (the simulator does it in simulation);
- ``commander_node``: broadcasts the shape-rate script to the team;
- ``recorder_node``: every topic of a run into one MCAP file; ``recording`` is that file's layout, read back
  by ``replay`` (republish a recording on its timing) and ``plot_run`` (draw it);
- ``view_node``: the live view (markers for Foxglove or RViz);
- ``estop``: the operator's e-stop client (``formpursuit-estop``); the robot side of the e-stop is
  ``robot.safety_node``, so the client sits here, with the operator;
- ``relay_node`` and ``rogue_node``: fault injection for experiments (a lossy network, a rogue publisher);
  they are test equipment a station runs against the team, not part of any robot.

Station code may use ``formpursuit_nodes.kit`` and the wire contract, neither ``robot`` nor ``launch`` (the
launcher starts station processes; they start nothing).
"""
