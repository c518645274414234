<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>wow_orin_runtime</name>
  <version>0.1.0</version>
  <description>What every Wow Orin node process shares: a signal-safe life (one shutdown order) and typed parameters.</description>
  <maintainer email="dev@wow-orin.org">Wow Orin developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
