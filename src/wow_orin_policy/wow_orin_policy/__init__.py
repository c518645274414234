"""Observation layout, networks, velocity estimator and the ROS 2 policy node."""
