# Wow Orin bus map (wow_orin_hw). Three RS-485 lines at 4.8 Mbaud, three A1 motors each
# (the most one line carries). Joints are named from the joint table in
# wow_orin_description; ratios and limits come from there, not from this file.
#   direction: +1 / -1, how the motor is mounted relative to the joint's positive sense
#   offset:    motor output angle (rad) when the joint is at zero; overwritten by the
#              calibration file (hw_node parameter calibration_file) after ~/calibrate
# A CAN bus instead: transport: can, interface: socketcan, channel: can0, fd: true,
# tx_id: 0x140, rx_id: 0x141 (tunnel framing in the package README).
# polling: threads (one thread per bus) or single_thread (one thread, one poll() over all
# tty buses, the C exchange; about half the driver CPU per cycle).
polling: threads
buses:
  - name: bus0
    transport: serial
    port: /dev/ttyUSB0
    baudrate: 4800000
    reply_timeout_s: 0.002
    retries: 1
    motors:
      - {id: 0, joint: left_hip_roll, direction: 1, offset: 0.0}
      - {id: 1, joint: left_hip_yaw, direction: 1, offset: 0.0}
      - {id: 2, joint: left_hip_pitch, direction: 1, offset: 0.0}
  - name: bus1
    transport: serial
    port: /dev/ttyUSB1
    baudrate: 4800000
    reply_timeout_s: 0.002
    retries: 1
    motors:
      - {id: 0, joint: left_knee, direction: 1, offset: 0.0}
      - {id: 1, joint: left_ankle, direction: 1, offset: 0.0}
      - {id: 2, joint: right_hip_yaw, direction: -1, offset: 0.0}
  - name: bus2
    transport: serial
    port: /dev/ttyUSB2
    baudrate: 4800000
    reply_timeout_s: 0.002
    retries: 1
    motors:
      - {id: 0, joint: right_hip_pitch, direction: -1, offset: 0.0}
      - {id: 1, joint: right_knee, direction: -1, offset: 0.0}
      - {id: 2, joint: right_ankle, direction: -1, offset: 0.0}
