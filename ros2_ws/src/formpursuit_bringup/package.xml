<?xml version="1.0"?>
<package format="3">
  <name>formpursuit_bringup</name>
  <version>0.1.0</version>
  <description>ros2 launch files of the formpursuit team (simulated, real, one robot), generated from the Python launcher's plan, and the formpursuit configuration files</description>
  <maintainer email="formpursuit@example.com">formpursuit maintainers</maintainer>
  <license>MIT</license>

  <exec_depend>formpursuit_nodes</exec_depend>
  <exec_depend>sim_bridge</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
