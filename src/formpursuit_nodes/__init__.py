"""ROS 2 nodes of formpursuit, by where they run (``docs/architecture.md``, "The ROS side"):

- ``robot``: what runs on each robot's computer (defender or attacker node, the safety layer; ``team_node``
  hosts every defender in one process);
- ``station``: what runs on the operator's station (referee of real runs, shape commander, recorder, replay
  and plots of recordings, live view, the e-stop client, fault-injection tools);
- ``launch``: how runs are started (the launcher ``formpursuit-launch``, the process harness also used by
  the tests, the generated ``ros2 launch`` files, the virtual LAN, the SROS2 policy);
- ``kit``: plumbing every node shares (parameters, clock, spin loop and shutdown, authentication, pose
  intake, the episode status).

The simulator node is the separate ament package ``sim_bridge``; it uses ``kit`` like the nodes here.  Nodes
only convert messages to arrays (``formpursuit_msgs_py``), call the core (``formpursuit.robot.agent``,
``formpursuit.world.unicycle``, ``formpursuit.world.attacker``, ``formpursuit.policies.commanded``,
``formpursuit.sim.referee``) and convert back; no algorithm lives here.
"""
