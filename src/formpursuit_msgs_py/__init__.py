"""formpursuit wire contract: topic names, QoS profiles and codecs to standard ROS 2 messages.

Custom ``.msg`` types cannot be built from the ROS 2 wheels, so every stream uses a standard message type and
the layout is fixed here, one module per stream, so that a node imports the streams it speaks and no other:

- ``poses`` (mocap ``PoseStamped``), ``commands`` (``cmd_vel``), ``shapes`` (the defenders' shape
  estimates), ``shape_rates`` (the commander's script), ``status`` (the episode status), ``estop``,
  ``clock`` (stamps and ``/clock``), ``diagnostics`` (health reports), ``markers`` (the live view),
  ``contacts`` (the simulator's contact reports);
- ``decoding``: what every codec shares (``DecodeError``, ``SafeDecoder``, ``ThrottledWarner``);
  ``json_payloads``: what the JSON streams (status, e-stop, contacts) share;
- ``topics`` and ``qos``: every stream's name and QoS profile;
- ``msgdefs``: the message definitions a recording embeds.

This module imports none of them (import ``formpursuit_msgs_py.poses``, say).  How processes are run and
isolated is not part of the contract: that is ``formpursuit_nodes.launch.processes``.
"""

__version__ = "0.1.0"
