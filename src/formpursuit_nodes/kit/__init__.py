"""Node plumbing shared by the robot, station and simulator nodes (no node of its own).

Imports neither ``robot``, ``station`` nor ``launch`` (``tests/ros/test_ros_layering.py``).
"""
