<?xml version="1.0"?>
<package format="3">
  <name>sim_bridge</name>
  <version>0.1.0</version>
  <description>Simulator node standing in for motion capture and TurtleBot3 bases</description>
  <maintainer email="formpursuit@example.com">formpursuit maintainers</maintainer>
  <license>MIT</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>formpursuit_msgs_py</exec_depend>
  <exec_depend>formpursuit_nodes</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
