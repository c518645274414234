# wow_orin_sim sim_node parameters (docs/interfaces.md#sim_node-parameters). Leg lengths come from `bundle` when it is set;
# thigh/shin are used only with an empty bundle.
sim_node:
  ros__parameters:
    thigh: 0.31             # m (nominal design)
    shin: 0.36              # m (nominal design)
    bundle: ""              # design bundle directory (design.json thigh_m/shin_m)
    real_time_factor: 1.0   # 1 real time, 0 as fast as possible
    lockstep: false         # true: advance one control period per command
    command_timeout: 0.5    # s of command silence before the damped safe state
