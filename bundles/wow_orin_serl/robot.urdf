<?xml version="1.0"?>
<robot name="wow_orin">
  <link name="base_link">
    <inertial><origin xyz="0 0 0.04" rpy="0 0 0"/><mass value="7.9"/>
      <inertia ixx="0.0708367" ixy="0" ixz="0" iyy="0.0431867" iyz="0" izz="0.0613567"/></inertial>
    <visual><origin xyz="0 0 0.04"/><geometry><box size="0.16 0.26 0.2"/></geometry></visual>
    <collision><origin xyz="0 0 0.04"/><geometry><box size="0.16 0.26 0.2"/></geometry></collision>
  </link>
  <link name="imu_link"/>
  <joint name="imu_joint" type="fixed"><parent link="base_link"/><child link="imu_link"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/></joint>
  <link name="left_hip_roll_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.15"/>
      <inertia ixx="9e-05" ixy="0" ixz="0" iyy="9e-05" iyz="0" izz="9e-05"/></inertial>
  </link>
  <joint name="left_hip_roll" type="revolute">
    <parent link="base_link"/><child link="left_hip_roll_link"/>
    <origin xyz="0 0.09 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.2" upper="0.2" effort="33.5" velocity="21"/>
  </joint>
  <link name="left_hip_yaw_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.5"/>
      <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0003"/></inertial>
  </link>
  <joint name="left_hip_yaw" type="revolute">
    <parent link="left_hip_roll_link"/><child link="left_hip_yaw_link"/>
    <origin xyz="0 0 -0.03" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.1" upper="1" effort="33.5" velocity="21"/>
  </joint>
  <link name="left_thigh_link">
    <inertial><origin xyz="0 0 -0.165" rpy="0 0 0"/><mass value="0.270896"/>
      <inertia ixx="0.00247361" ixy="0" ixz="0" iyy="0.00247361" iyz="0" izz="3.04757e-05"/></inertial>
    <visual><origin xyz="0 0 -0.165"/><geometry><cylinder length="0.33" radius="0.015"/></geometry></visual>
  </link>
  <joint name="left_hip_pitch" type="revolute">
    <parent link="left_hip_yaw_link"/><child link="left_thigh_link"/>
    <origin xyz="0 0 -0.03" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="33.5" velocity="21"/>
  </joint>
  <link name="left_shin_link">
    <inertial><origin xyz="0 0 -0.17" rpy="0 0 0"/><mass value="0.279104"/>
      <inertia ixx="0.00270441" ixy="0" ixz="0" iyy="0.00270441" iyz="0" izz="3.13993e-05"/></inertial>
    <visual><origin xyz="0 0 -0.17"/><geometry><cylinder length="0.34" radius="0.015"/></geometry></visual>
  </link>
  <joint name="left_knee" type="revolute">
    <parent link="left_thigh_link"/><child link="left_shin_link"/>
    <origin xyz="0 0 -0.33" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="50.25" velocity="14"/>
  </joint>
  <link name="left_foot_link">
    <inertial><origin xyz="0.025 0 -0.025" rpy="0 0 0"/><mass value="0.1"/>
      <inertia ixx="3.33333e-05" ixy="0" ixz="0" iyy="0.000216667" iyz="0" izz="0.000243333"/></inertial>
    <visual><origin xyz="0.025 0 -0.025"/><geometry><box size="0.16 0.06 0.02"/></geometry></visual>
    <collision><origin xyz="0.025 0 -0.025"/><geometry><box size="0.16 0.06 0.02"/></geometry></collision>
  </link>
  <joint name="left_ankle" type="revolute">
    <parent link="left_shin_link"/><child link="left_foot_link"/>
    <origin xyz="0 0 -0.34" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.75" upper="0.75" effort="67" velocity="10.5"/>
  </joint>
  <link name="right_hip_roll_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.15"/>
      <inertia ixx="9e-05" ixy="0" ixz="0" iyy="9e-05" iyz="0" izz="9e-05"/></inertial>
  </link>
  <joint name="right_hip_roll" type="revolute">
    <parent link="base_link"/><child link="right_hip_roll_link"/>
    <origin xyz="0 -0.09 0" rpy="0 0 0"/><axis xyz="-1 0 0"/>
    <limit lower="-0.2" upper="0.2" effort="33.5" velocity="21"/>
    <mimic joint="left_hip_roll" multiplier="-1" offset="0"/>
  </joint>
  <link name="right_hip_yaw_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.5"/>
      <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0003"/></inertial>
  </link>
  <joint name="right_hip_yaw" type="revolute">
    <parent link="right_hip_roll_link"/><child link="right_hip_yaw_link"/>
    <origin xyz="0 0 -0.03" rpy="0 0 0"/><axis xyz="0 0 -1"/>
    <limit lower="-0.1" upper="1" effort="33.5" velocity="21"/>
  </joint>
  <link name="right_thigh_link">
    <inertial><origin xyz="0 0 -0.165" rpy="0 0 0"/><mass value="0.270896"/>
      <inertia ixx="0.00247361" ixy="0" ixz="0" iyy="0.00247361" iyz="0" izz="3.04757e-05"/></inertial>
    <visual><origin xyz="0 0 -0.165"/><geometry><cylinder length="0.33" radius="0.015"/></geometry></visual>
  </link>
  <joint name="right_hip_pitch" type="revolute">
    <parent link="right_hip_yaw_link"/><child link="right_thigh_link"/>
    <origin xyz="0 0 -0.03" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="33.5" velocity="21"/>
  </joint>
  <link name="right_shin_link">
    <inertial><origin xyz="0 0 -0.17" rpy="0 0 0"/><mass value="0.279104"/>
      <inertia ixx="0.00270441" ixy="0" ixz="0" iyy="0.00270441" iyz="0" izz="3.13993e-05"/></inertial>
    <visual><origin xyz="0 0 -0.17"/><geometry><cylinder length="0.34" radius="0.015"/></geometry></visual>
  </link>
  <joint name="right_knee" type="revolute">
    <parent link="right_thigh_link"/><child link="right_shin_link"/>
    <origin xyz="0 0 -0.33" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="50.25" velocity="14"/>
  </joint>
  <link name="right_foot_link">
    <inertial><origin xyz="0.025 0 -0.025" rpy="0 0 0"/><mass value="0.1"/>
      <inertia ixx="3.33333e-05" ixy="0" ixz="0" iyy="0.000216667" iyz="0" izz="0.000243333"/></inertial>
    <visual><origin xyz="0.025 0 -0.025"/><geometry><box size="0.16 0.06 0.02"/></geometry></visual>
    <collision><origin xyz="0.025 0 -0.025"/><geometry><box size="0.16 0.06 0.02"/></geometry></collision>
  </link>
  <joint name="right_ankle" type="revolute">
    <parent link="right_shin_link"/><child link="right_foot_link"/>
    <origin xyz="0 0 -0.34" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.75" upper="0.75" effort="67" velocity="10.5"/>
  </joint>
</robot>
