"""MuJoCo physics for Wow Orin: the batched engine for training and the ROS 2 simulation node."""
