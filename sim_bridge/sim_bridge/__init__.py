"""Simulator standing in for motion capture and TurtleBot3 bases (see ``sim_node``).

Its own ament package rather than a layer of ``formpursuit_nodes``: it is the one node that needs the
batched simulator, so a robot's install of ``formpursuit_nodes`` goes without it.  It builds on
``formpursuit_nodes.kit`` alone (``tests/ros/test_ros_layering.py``).
"""
