"""Monte-Carlo evaluation of policies over scenarios (``evaluate``), the figures of episodes and training
(``plots``), and the fault experiments' tools (``link_faults``: the per-message network faults the ROS 2
relay node applies)."""
