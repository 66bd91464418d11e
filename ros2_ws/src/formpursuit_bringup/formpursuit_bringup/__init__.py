"""formpursuit_bringup: ``ros2 launch`` files and the installed ``config/`` (no code of its own)."""
