"""What a lab watches while the robots run: each robot's health from its counters and ages (``health``),
the team's readiness to start, and the geometry of the live view (``view``: each defender's arc, circles).

No ROS here: the nodes feed arrivals and counters in, and turn the reports and shapes into
``diagnostic_msgs`` and ``visualization_msgs`` messages.
"""
