# wow_orin_policy policy_node parameters: everything (gains, default pose, joint order,
# observation layout) comes from the design bundle (docs/bundle.md).
policy_node:
  ros__parameters:
    bundle: ""              # design bundle directory; set it on the command line or here
