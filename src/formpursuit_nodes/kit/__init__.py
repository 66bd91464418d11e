"""Node plumbing shared by the robot, station and simulator nodes; no node of its own, no algorithm.

- ``params``: parameter tables (``ParamSpec``), declared read-only and read once; parameter files;
- ``clock``: the node's clock in seconds;
- ``spin``: the life of a node process (``run_nodes``: init, executor, spin loop, final messages, end);
- ``shutdown``: the stop signals and the launcher's watchdog pipe, as a node process sees them (no rclpy);
- ``config``: the core configuration and shape policy named by a node's parameters;
- ``auth``: key parameters, key ring and signer (message authentication);
- ``poses``: mocap pose intake (topic-template parameters, freshness);
- ``episode_node``: ``EpisodeNode``, a node that follows the episode status (commander, every robot node);
- ``judge`` and ``health``: what a node that decides the episode uses (simulator, referee): the status it
  announces, the recorder's and the team's readiness.

The robot nodes' common base (``RobotNode``) is not here but in ``robot.robot_node``: only robot nodes use
it.  Imports neither ``robot``, ``station`` nor ``launch`` (``tests/ros/test_ros_layering.py``).
"""
