<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>serl_codesign</name>
  <version>0.1.0</version>
  <description>SERL: structure evolution by RL, distillation, sweeps and evaluation.</description>
  <maintainer email="dev@wow-orin.org">Wow Orin developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>wow_orin_description</exec_depend>
  <exec_depend>wow_orin_sim</exec_depend>
  <exec_depend>wow_orin_policy</exec_depend>
  <exec_depend>wow_orin_runtime</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- pip: torch -->
  <!-- pip: rsl-rl-lib -->
  <!-- pip: tensordict -->
  <!-- pip: ray -->
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
