<mujoco model="wow_orin">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast"/>
  <size memory="2M"/>
  <default>
    <default class="visual"><geom contype="0" conaffinity="0" group="1" density="0"
        rgba="0.2 0.2 0.2 1"/></default>
    <default class="contact"><geom contype="1" conaffinity="0" condim="3" density="0"
        friction="1.0 0.005 0.0001" rgba="0.8 0.4 0.1 1"/></default>
  </default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1=".25 .3 .35" rgb2=".35 .4 .45"
             width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="8 8"/>
  </asset>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="0" conaffinity="1" priority="1" friction="1 0.005 0.0001"/>
    <body name="base_link" pos="0 0 0.744176">
      <freejoint name="root"/>
      <inertial pos="0 0 0.04" mass="7.9" diaginertia="0.0708367 0.0431867 0.0613567"/>
      <geom name="pelvis_geom" class="contact" type="box" pos="0 0 0.04"
            size="0.08 0.13 0.1" rgba="0.6 0.6 0.65 1"/>
      <site name="imu_link" pos="0 0 0.05" size="0.01"/>
      
    <body name="left_hip_roll_link" pos="0 0.09 0">
      <joint name="left_hip_roll" type="hinge" axis="1 0 0" range="-0.2 0.2" armature="0.0024843" damping="1.89524" frictionloss="0.05"/>
      <inertial pos="0 0 0" mass="0.15" diaginertia="9e-05 9e-05 9e-05"/>
      <geom name="left_hip_roll_geom" class="visual" type="box" size="0.03 0.03 0.03"/>
      <body name="left_hip_yaw_link" pos="0 0 -0.03">
        <joint name="left_hip_yaw" type="hinge" axis="0 0 1" range="-0.1 1" armature="0.0024843" damping="1.89524" frictionloss="0.05"/>
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.0003 0.0003 0.0003"/>
        <geom name="left_hip_yaw_geom" class="visual" type="cylinder" size="0.045 0.03"
              euler="1.5708 0 0"/>
        <body name="left_thigh_link" pos="0 0 -0.03">
          <joint name="left_hip_pitch" type="hinge" axis="0 1 0" range="-1.5 1.5" armature="0.0024843" damping="1.89524" frictionloss="0.05"/>
          <inertial pos="0 0 -0.165" mass="0.270896" diaginertia="0.00247361 0.00247361 3.04757e-05"/>
          <geom name="left_thigh_geom" class="visual" type="capsule"
                fromto="0 0 0 0 0 -0.33" size="0.015"/>
          <body name="left_shin_link" pos="0 0 -0.33">
            <joint name="left_knee" type="hinge" axis="0 1 0" range="-1.5 1.5" armature="0.00558967" damping="3.88929" frictionloss="0.05"/>
            <inertial pos="0 0 -0.17" mass="0.279104" diaginertia="0.00270441 0.00270441 3.13993e-05"/>
            <geom name="left_shin_geom" class="visual" type="capsule"
                  fromto="0 0 0 0 0 -0.34" size="0.015"/>
            <body name="left_foot_link" pos="0 0 -0.34">
              <joint name="left_ankle" type="hinge" axis="0 1 0" range="-0.75 0.75" armature="0.0099372" damping="6.68095" frictionloss="0.05"/>
              <inertial pos="0.025 0 -0.025" mass="0.1" diaginertia="3.33333e-05 0.000216667 0.000243333"/>
              <geom name="left_foot_geom" class="contact" type="box" pos="0.025 0 -0.025"
                    size="0.08 0.03 0.01"/>
              <site name="left_foot" pos="0.025 0 -0.035"
                    size="0.01"/>
              <site name="left_foot_touch" type="box" pos="0.025 0 -0.025" group="4"
                    size="0.085 0.035 0.015"/>
            </body>
          </body>
        </body>
      </body>
    </body>
      
    <body name="right_hip_roll_link" pos="0 -0.09 0">
      <joint name="right_hip_roll" type="hinge" axis="-1 0 0" range="-0.2 0.2" armature="0.0024843" damping="0.3" frictionloss="0.05"/>
      <inertial pos="0 0 0" mass="0.15" diaginertia="9e-05 9e-05 9e-05"/>
      <geom name="right_hip_roll_geom" class="visual" type="box" size="0.03 0.03 0.03"/>
      <body name="right_hip_yaw_link" pos="0 0 -0.03">
        <joint name="right_hip_yaw" type="hinge" axis="0 0 -1" range="-0.1 1" armature="0.0024843" damping="1.89524" frictionloss="0.05"/>
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.0003 0.0003 0.0003"/>
        <geom name="right_hip_yaw_geom" class="visual" type="cylinder" size="0.045 0.03"
              euler="1.5708 0 0"/>
        <body name="right_thigh_link" pos="0 0 -0.03">
          <joint name="right_hip_pitch" type="hinge" axis="0 1 0" range="-1.5 1.5" armature="0.0024843" damping="1.89524" frictionloss="0.05"/>
          <inertial pos="0 0 -0.165" mass="0.270896" diaginertia="0.00247361 0.00247361 3.04757e-05"/>
          <geom name="right_thigh_geom" class="visual" type="capsule"
                fromto="0 0 0 0 0 -0.33" size="0.015"/>
          <body name="right_shin_link" pos="0 0 -0.33">
            <joint name="right_knee" type="hinge" axis="0 1 0" range="-1.5 1.5" armature="0.00558967" damping="3.88929" frictionloss="0.05"/>
            <inertial pos="0 0 -0.17" mass="0.279104" diaginertia="0.00270441 0.00270441 3.13993e-05"/>
            <geom name="right_shin_geom" class="visual" type="capsule"
                  fromto="0 0 0 0 0 -0.34" size="0.015"/>
            <body name="right_foot_link" pos="0 0 -0.34">
              <joint name="right_ankle" type="hinge" axis="0 1 0" range="-0.75 0.75" armature="0.0099372" damping="6.68095" frictionloss="0.05"/>
              <inertial pos="0.025 0 -0.025" mass="0.1" diaginertia="3.33333e-05 0.000216667 0.000243333"/>
              <geom name="right_foot_geom" class="contact" type="box" pos="0.025 0 -0.025"
                    size="0.08 0.03 0.01"/>
              <site name="right_foot" pos="0.025 0 -0.035"
                    size="0.01"/>
              <site name="right_foot_touch" type="box" pos="0.025 0 -0.025" group="4"
                    size="0.085 0.035 0.015"/>
            </body>
          </body>
        </body>
      </body>
    </body>
    </body>
  </worldbody>
  <equality>
    <joint name="hip_roll_coupling" joint1="right_hip_roll" joint2="left_hip_roll"
           polycoef="0 -1 0 0 0" solref="0.005 1"/>
  </equality>
  <actuator>
    <position name="left_hip_roll" joint="left_hip_roll" kp="100" kv="3" ctrlrange="-0.2 0.2" forcerange="-33.5 33.5"/>
    <position name="left_hip_yaw" joint="left_hip_yaw" kp="100" kv="3" ctrlrange="-0.1 1" forcerange="-33.5 33.5"/>
    <position name="left_hip_pitch" joint="left_hip_pitch" kp="100" kv="3" ctrlrange="-1.5 1.5" forcerange="-33.5 33.5"/>
    <position name="left_knee" joint="left_knee" kp="150" kv="3" ctrlrange="-1.5 1.5" forcerange="-50.25 50.25"/>
    <position name="left_ankle" joint="left_ankle" kp="150" kv="3" ctrlrange="-0.75 0.75" forcerange="-67 67"/>
    <position name="right_hip_yaw" joint="right_hip_yaw" kp="100" kv="3" ctrlrange="-0.1 1" forcerange="-33.5 33.5"/>
    <position name="right_hip_pitch" joint="right_hip_pitch" kp="100" kv="3" ctrlrange="-1.5 1.5" forcerange="-33.5 33.5"/>
    <position name="right_knee" joint="right_knee" kp="150" kv="3" ctrlrange="-1.5 1.5" forcerange="-50.25 50.25"/>
    <position name="right_ankle" joint="right_ankle" kp="150" kv="3" ctrlrange="-0.75 0.75" forcerange="-67 67"/>
  </actuator>
  <sensor>
    <gyro name="imu_gyro" site="imu_link"/>
    <accelerometer name="imu_acc" site="imu_link"/>
    <framequat name="imu_quat" objtype="site" objname="imu_link"/>
    <jointpos name="left_hip_roll_pos" joint="left_hip_roll"/>
    <jointpos name="left_hip_yaw_pos" joint="left_hip_yaw"/>
    <jointpos name="left_hip_pitch_pos" joint="left_hip_pitch"/>
    <jointpos name="left_knee_pos" joint="left_knee"/>
    <jointpos name="left_ankle_pos" joint="left_ankle"/>
    <jointpos name="right_hip_roll_pos" joint="right_hip_roll"/>
    <jointpos name="right_hip_yaw_pos" joint="right_hip_yaw"/>
    <jointpos name="right_hip_pitch_pos" joint="right_hip_pitch"/>
    <jointpos name="right_knee_pos" joint="right_knee"/>
    <jointpos name="right_ankle_pos" joint="right_ankle"/>
    <jointvel name="left_hip_roll_vel" joint="left_hip_roll"/>
    <jointvel name="left_hip_yaw_vel" joint="left_hip_yaw"/>
    <jointvel name="left_hip_pitch_vel" joint="left_hip_pitch"/>
    <jointvel name="left_knee_vel" joint="left_knee"/>
    <jointvel name="left_ankle_vel" joint="left_ankle"/>
    <jointvel name="right_hip_roll_vel" joint="right_hip_roll"/>
    <jointvel name="right_hip_yaw_vel" joint="right_hip_yaw"/>
    <jointvel name="right_hip_pitch_vel" joint="right_hip_pitch"/>
    <jointvel name="right_knee_vel" joint="right_knee"/>
    <jointvel name="right_ankle_vel" joint="right_ankle"/>
    <actuatorfrc name="left_hip_roll_tau" actuator="left_hip_roll"/>
    <actuatorfrc name="left_hip_yaw_tau" actuator="left_hip_yaw"/>
    <actuatorfrc name="left_hip_pitch_tau" actuator="left_hip_pitch"/>
    <actuatorfrc name="left_knee_tau" actuator="left_knee"/>
    <actuatorfrc name="left_ankle_tau" actuator="left_ankle"/>
    <actuatorfrc name="right_hip_yaw_tau" actuator="right_hip_yaw"/>
    <actuatorfrc name="right_hip_pitch_tau" actuator="right_hip_pitch"/>
    <actuatorfrc name="right_knee_tau" actuator="right_knee"/>
    <actuatorfrc name="right_ankle_tau" actuator="right_ankle"/>
    <framepos name="left_foot_pos" objtype="site" objname="left_foot"/>
    <framelinvel name="left_foot_vel" objtype="site" objname="left_foot"/>
    <touch name="left_foot_force" site="left_foot_touch"/>
    <framepos name="right_foot_pos" objtype="site" objname="right_foot"/>
    <framelinvel name="right_foot_vel" objtype="site" objname="right_foot"/>
    <touch name="right_foot_force" site="right_foot_touch"/>
  </sensor>
  <keyframe>
    <key name="home" qpos="0 0 0.744176 1 0 0 0 0 0 -0.253811 0.5 -0.246189 -0 0 -0.253811 0.5 -0.246189" ctrl="0 0 -0.253811 0.5 -0.246189 0 -0.253811 0.5 -0.246189"/>
  </keyframe>
</mujoco>
