"""formpursuit: multi-robot pursuit in a parameterized arc formation (ROS-free core)."""

__version__ = "0.1.0"
