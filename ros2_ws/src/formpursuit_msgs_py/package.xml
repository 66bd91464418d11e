<?xml version="1.0"?>
<package format="3">
  <name>formpursuit_msgs_py</name>
  <version>0.1.0</version>
  <description>formpursuit wire contract: topic names, QoS profiles and codecs to standard ROS 2 messages</description>
  <maintainer email="formpursuit@example.com">formpursuit maintainers</maintainer>
  <license>MIT</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
