"""The robot for RViz (issue 18): the sim and hardware nodes publish the running design's URDF
on robot_description with transient-local durability, so a subscriber that joins later (RViz,
robot_state_publisher) still gets it."""

from __future__ import annotations

import subprocess
import threading
import time

import pytest
import rclpy
from conftest import installed_exe
from policy_util import stop
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from wow_orin_description.urdf import build_urdf

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


@pytest.mark.parametrize(("pkg", "exe", "params"), [
    ("wow_orin_sim", "sim_node", ["thigh:=0.33", "shin:=0.35"]),
    ("wow_orin_hw", "hw_node", ["emulate:=true", "thigh:=0.33", "shin:=0.35"]),
], ids=["sim_node", "hw_node"])
def test_late_subscriber_gets_the_running_designs_urdf(ros_env, pkg, exe, params) -> None:
    args = [installed_exe(pkg, exe), "--ros-args"] + [a for p in params for a in ("-p", p)]
    proc = subprocess.Popen(args, env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = Node("description_listener", context=ctx)
    got: list[str] = []
    executor = SingleThreadedExecutor(context=ctx)
    try:
        time.sleep(4.0)  # join late: the node has published long before
        assert proc.poll() is None, proc.communicate()[0]
        node.create_subscription(String, "/robot_description", lambda m: got.append(m.data), LATCHED)
        executor.add_node(node)
        threading.Thread(target=executor.spin, daemon=True).start()
        deadline = time.monotonic() + 30
        while not got and time.monotonic() < deadline:
            time.sleep(0.1)
        assert got, f"{exe} published no robot_description"
        assert got[0] == build_urdf(0.33, 0.35)
    finally:
        out = stop(proc)
        executor.shutdown()
        node.destroy_node()
        ctx.shutdown()
    assert "Traceback" not in out
