<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>platoon_core</name>
  <version>0.1.0</version>
  <description>The ROS-free core of the platoon testbed: laws, vehicle models, topologies, the run protocol, the reference engine, bags and the study.</description>
  <maintainer email="platoon@example.org">platoon developers</maintainer>
  <license>Apache-2.0</license>

  <!-- Its dependencies that rosdep resolves (tests/nodes/test_package.py checks each against rosdistro). -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-rich</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- mcap, zstandard, lz4 and distributed have no rosdep key: pip install ./platoon_core installs them from its
       pyproject.toml (the test fails once rosdistro has one, so that it is declared here). -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
