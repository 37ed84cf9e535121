<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>platoon_nodes</name>
  <version>0.1.0</version>
  <description>Vehicle and supervisor nodes of the platoon testbed (thin shells around platoon_core).</description>
  <maintainer email="platoon@example.org">platoon developers</maintainer>
  <license>Apache-2.0</license>

  <!-- Every module the nodes, the launcher and the launch file import (tests/nodes/test_package.py checks it). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosidl_parser</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosbag2_interfaces</exec_depend>
  <exec_depend>platoon_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- The ROS-free core: a package of this workspace (ros_ws/src/platoon_core), with its own dependencies. -->
  <exec_depend>platoon_core</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- Only for the live view (the foxglove option of spawn_platoon.py and replay_bag.py), which has no rosdep key:
       pip install foxglove-sdk. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
