"""Simulation bringup: MuJoCo sim node + policy + bag recorder (needs a full ROS 2 install).

    ros2 launch wow_orin_bringup sim.launch.py bundle:=/path/to/bundle record:=true
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    config = os.path.join(get_package_share_directory("wow_orin_bringup"), "config")
    bundle = LaunchConfiguration("bundle")
    use_sim_time = {"use_sim_time": True}  # every node: the sim publishes /clock and stamps in sim time
    return LaunchDescription([
        DeclareLaunchArgument("bundle", default_value="", description="design bundle directory"),
        DeclareLaunchArgument("record", default_value="true", description="record a bag"),
        DeclareLaunchArgument("bag", default_value="sim_run", description="bag directory"),
        Node(package="wow_orin_sim", executable="sim_node", name="sim_node", output="screen",
             parameters=[os.path.join(config, "sim.yaml"), {"bundle": bundle}, use_sim_time]),
        Node(package="wow_orin_policy", executable="policy_node", name="policy_node",
             output="screen",
             parameters=[os.path.join(config, "policy.yaml"), {"bundle": bundle}, use_sim_time]),
        Node(package="wow_orin_bag", executable="record", name="recorder", output="screen",
             arguments=["-o", LaunchConfiguration("bag"), "--all"], parameters=[use_sim_time],
             condition=IfCondition(LaunchConfiguration("record"))),
    ])
