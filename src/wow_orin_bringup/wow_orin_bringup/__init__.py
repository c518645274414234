"""Wow Orin bringup: rosbag2-compatible MCAP recording, replay and inspection, launch files."""
