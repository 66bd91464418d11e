<?xml version="1.0"?>
<package format="3">
  <name>formpursuit_nodes</name>
  <version>0.1.0</version>
  <description>formpursuit robot nodes (defender, attacker, shape commander, recorder), replay, plot-run, the Python launcher and its loopback process harness</description>
  <maintainer email="formpursuit@example.com">formpursuit maintainers</maintainer>
  <license>MIT</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>formpursuit_msgs_py</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
