"""Two robots in one ROS domain (issue 18): sim + policy pairs under /robot1 and /robot2 (the
`-r __ns:=` remap, as `ros2 run ... --ros-args -r __ns:=/robot1`). Robot 1 is told to walk,
robot 2 to stand: robot 1 walks, robot 2 does not walk forward and stays upright, and each
command topic has exactly its own robot's policy on it, so neither hears the other."""

from __future__ import annotations

import threading
import time

import rclpy
from conftest import ROOT, installed_exe
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from policy_util import stop
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

BUNDLE = ROOT / "bundles" / "wow_orin_serl"


def _start(pkg: str, exe: str, ns: str, env: dict) -> object:
    import subprocess

    # Lockstep (the sim advances one control period per command): the walk is the same on a
    # loaded machine, only slower in wall time. Two sims are two worlds, each with its own time:
    # robot 2's sim and policy take their clock on /robot2/clock (one clock per topic), so robot
    # 2's policy ticks on its own sim's time, not on robot 1's.
    clock = ["-r", "/clock:=/robot2/clock"] if ns == "/robot2" else []
    return subprocess.Popen([installed_exe(pkg, exe), "--ros-args", "-r", f"__ns:={ns}", "-p", f"bundle:={BUNDLE}",
                             "-p", "lockstep:=true", *clock], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def test_two_namespaced_robots_walk_side_by_side_without_crosstalk(ros_env) -> None:
    procs = [_start(pkg, exe, ns, ros_env) for ns in ("/robot1", "/robot2")
             for pkg, exe in (("wow_orin_sim", "sim_node"), ("wow_orin_policy", "policy_node"))]
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = Node("namespace_test", context=ctx)
    odom: dict[str, list[tuple[float, float, float]]] = {"/robot1": [], "/robot2": []}
    estimates = {"/robot1": 0, "/robot2": 0}
    for ns in odom:
        node.create_subscription(Odometry, f"{ns}/odom",
                                 lambda m, ns=ns: odom[ns].append((m.pose.pose.position.x, m.pose.pose.position.y,
                                                                   m.pose.pose.position.z,
                                                                   m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec)),
                                 10)
        node.create_subscription(Odometry, f"{ns}/odom/estimate",
                                 lambda m, ns=ns: estimates.__setitem__(ns, estimates[ns] + 1), 10)
    cmd = {ns: node.create_publisher(Twist, f"{ns}/cmd_vel", 10) for ns in odom}
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    spin = threading.Thread(target=executor.spin, daemon=True)
    spin.start()
    try:
        deadline = time.monotonic() + 60
        while not all(odom.values()) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert all(odom.values()), "a sim published no odometry"
        while not all(estimates.values()) and time.monotonic() < deadline:  # both policies running
            time.sleep(0.2)
        walk, still = Twist(), Twist()
        walk.linear.x = 0.4

        def command_until(sim_s: float) -> None:  # both robots' sim time past sim_s (or 120 s wall)
            end = time.monotonic() + 120
            while min(odom[ns][-1][3] for ns in odom) < sim_s and time.monotonic() < end:
                cmd["/robot1"].publish(walk)
                cmd["/robot2"].publish(still)
                time.sleep(0.05)

        command_until(2.0)  # past the 1 s ramp to the default pose
        start = {ns: odom[ns][-1] for ns in odom}
        command_until(max(start[ns][3] for ns in odom) + 8.0)
        end = {ns: odom[ns][-1] for ns in odom}
        moved = {ns: end[ns][0] - start[ns][0] for ns in odom}
        assert min(end[ns][3] - start[ns][3] for ns in odom) > 7.0, "the sims did not advance 8 s"
        assert moved["/robot1"] > 1.0, f"robot 1 did not walk: {moved}"  # 0.4 m/s for 8 s
        # Robot 2 may drift while standing, but hearing robot 1's command would carry it forward.
        assert moved["/robot2"] < 0.25, f"robot 2 walked forward although told to stand: {moved}"
        for ns in odom:  # the graph: each robot's command topic has exactly its own policy
            assert node.count_publishers(f"{ns}/joint_commands") == 1
            assert node.count_subscribers(f"{ns}/joint_commands") >= 1
        assert node.count_publishers("/joint_commands") == 0
        assert min(end[ns][2] for ns in odom) > 0.5, f"a robot fell: {end}"
        assert all(estimates.values()), f"no estimate on odom/estimate: {estimates}"
        for p in procs:
            assert p.poll() is None, "a node died"
    finally:
        outs = [stop(p) for p in procs]
        executor.shutdown()
        node.destroy_node()
        ctx.shutdown()
    assert not any("Traceback" in o for o in outs)
