<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>wow_orin_bag</name>
  <version>0.1.0</version>
  <description>rosbag2-compatible bags without the rosbag2 wheel: MCAP/.db3 reading, MCAP writing, a recorder and a replayer node, info; `wow-orin-bag record|play|info`.</description>
  <maintainer email="dev@wow-orin.org">Wow Orin developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>wow_orin_runtime</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <exec_depend>python3-lz4</exec_depend>
  <!-- pip: mcap -->
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
