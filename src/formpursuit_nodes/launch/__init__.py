"""How a run is started: the launcher and everything it needs to start, isolate and stop processes.

- ``launcher``: ``formpursuit-launch``, the plan of a run's processes (``build_children``) and its runner;
- ``processes``: the process harness (loopback environment, network namespaces, stopping rules, groups),
  shared with the multi-process tests and benchmarks; imports no rclpy;
- ``bringup``: the ``ros2 launch`` files of ``formpursuit_bringup``, generated from the launcher's plan;
- ``lan``: a team of separate computers on one machine (network namespaces on a virtual LAN);
- ``sros2_policy``: the team's SROS2 access-control policy, written for the processes the launcher runs.

Nothing under ``src/`` or ``sim_bridge/`` imports this package except the package itself; the console
scripts and the tests may.  The launcher starts the other layers' nodes as ``python -m`` modules (module
paths as strings in ``launcher.build_children``), which is how it can import them without them importing it.
"""
