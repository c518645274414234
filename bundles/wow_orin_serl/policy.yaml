format_version: 2
joint_names:
- left_hip_roll
- left_hip_yaw
- left_hip_pitch
- left_knee
- left_ankle
- right_hip_yaw
- right_hip_pitch
- right_knee
- right_ankle
default_pose:
- 0.0
- 0.0
- -0.25381105500018736
- 0.5
- -0.24618894499981264
- 0.0
- -0.25381105500018736
- 0.5
- -0.24618894499981264
action_scale: 0.25
action_clip: 5.0
kp:
- 100.0
- 100.0
- 100.0
- 150.0
- 150.0
- 100.0
- 100.0
- 150.0
- 150.0
kd:
- 3.0
- 3.0
- 3.0
- 3.0
- 3.0
- 3.0
- 3.0
- 3.0
- 3.0
control_dt: 0.02
observation:
  ang_vel_scale: 0.25
  command_scale:
  - 2.0
  - 2.0
  - 0.25
  joint_pos_scale: 1.0
  joint_vel_scale: 0.05
  gait_period_s: 0.8
  noise_ang_vel: 0.2
  noise_gravity: 0.05
  noise_joint_pos: 0.01
  noise_joint_vel: 1.5
  terms:
  - name: base_ang_vel
    size: 3
  - name: projected_gravity
    size: 3
  - name: command
    size: 3
  - name: joint_pos
    size: 9
  - name: joint_vel
    size: 9
  - name: last_action
    size: 9
  - name: gait_phase
    size: 2
  dim: 38
student:
  file: student.safetensors
  format: safetensors
  input_dim: 38
  outputs:
    action: 9
    velocity_estimate: 3
  layout:
    activation: elu
    obs_dim: 38
    estimator_dims:
    - 64
    - 32
    rnn_type: gru
    rnn_hidden_dim: 64
    head_dims:
    - 128
    - 64
    velocity_scale: 2.0
    estimator_memory: true
    estimator_history: 1
estimator:
  type: kalman
  process_noise_acc: 2.0
  measurement_noise_vel: 0.15
  initial_std: 0.5
commands:
  vx:
  - -0.3
  - 0.8
  vy:
  - -0.3
  - 0.3
  yaw_rate:
  - -0.6
  - 0.6
