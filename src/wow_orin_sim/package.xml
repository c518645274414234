<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>wow_orin_sim</name>
  <version>0.1.0</version>
  <description>MuJoCo physics for Wow Orin: the batched engine for training (C MuJoCo or MuJoCo Warp) and the ROS 2 simulation node.</description>
  <maintainer email="dev@wow-orin.org">Wow Orin developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>wow_orin_description</exec_depend>
  <exec_depend>wow_orin_runtime</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-mujoco-pip</exec_depend>
  <!-- pip: imageio-ffmpeg -->
  <!-- pip: mujoco-warp -->
  <!-- pip: warp-lang -->
  <!-- pip: torch -->
  <exec_depend>python3-pil</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
