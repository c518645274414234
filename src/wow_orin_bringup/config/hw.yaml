# wow_orin_hw hw_node parameters.
hw_node:
  ros__parameters:
    bus_config: ""          # bus map YAML (empty: the buses.yaml shipped with wow_orin_hw)
    calibration_file: ""    # joint offsets written by ~/calibrate (empty: offsets in the bus map)
    command_timeout: 0.5    # s of command silence before the damped safe state
