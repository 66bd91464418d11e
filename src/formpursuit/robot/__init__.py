"""What one robot computes on its own computer: one defender's tick (``agent``).  The ROS nodes call this
package and convert messages to arrays and back.  Depends on ``policies``, ``world`` and ``settings``."""
