"""The cmd_vel timeout's must-show: the real sim_node and policy_node over DDS (lockstep, sim
time), the committed bundle walking at 0.3 m/s on a /cmd_vel publisher in its own process.
That publisher is killed (SIGKILL): within 2 s of `cmd_vel_timeout` the sim's ground-truth
forward speed, averaged over 1 s, is below 0.05 m/s, with one warning from the policy node.
Before the timeout the robot walked on for good (0.21-0.24 m/s 15 s later)."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from conftest import installed_exe
from nav_msgs.msg import Odometry
from policy_util import start, stop
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy

ROOT = Path(__file__).resolve().parents[1]
BUNDLE = ROOT / "bundles" / "wow_orin_serl"
SPEED = 0.3
TIMEOUT = 0.5  # the node's default cmd_vel_timeout
PUBLISHER = f"""
import time, rclpy
from geometry_msgs.msg import Twist
rclpy.init()
n = rclpy.create_node("teleop")
pub = n.create_publisher(Twist, "/cmd_vel", 10)
m = Twist()
m.linear.x = {SPEED}
print("publishing", flush=True)
while True:
    pub.publish(m)
    time.sleep(0.02)
"""


class GroundTruth:
    """The sim's /odom: (sim stamp, body forward speed)."""

    def __init__(self) -> None:
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("cmd_vel_test", context=self.ctx)
        self.lock = threading.Lock()
        self.samples: list[tuple[float, float]] = []
        self.node.create_subscription(Odometry, "/odom", self._on_odom,
                                      QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE))
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.thread = threading.Thread(target=self.ex.spin, daemon=True)
        self.thread.start()

    def _on_odom(self, m: Odometry) -> None:
        with self.lock:
            self.samples.append((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, m.twist.twist.linear.x))

    def now(self) -> float:
        with self.lock:
            return self.samples[-1][0] if self.samples else 0.0

    def wait_until(self, t: float, procs: list[subprocess.Popen], timeout: float = 120.0) -> None:
        deadline = time.monotonic() + timeout
        while self.now() < t:
            assert all(p.poll() is None for p in procs), "a node exited"
            assert time.monotonic() < deadline, f"sim time stuck at {self.now():.2f} s (waiting for {t:.2f} s)"
            time.sleep(0.02)

    def mean_speed(self, t0: float, t1: float) -> float:
        with self.lock:
            v = [vx for t, vx in self.samples if t0 <= t < t1]
        assert len(v) > 50, (t0, t1, len(v))
        return float(np.mean(v))

    def close(self) -> None:
        self.ex.shutdown(timeout_sec=10.0)
        self.thread.join(timeout=10.0)  # spin has returned: the context may go (a loaded machine)
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


@pytest.mark.skipif(not BUNDLE.is_dir(), reason="no committed bundle at bundles/wow_orin_serl")
def test_killed_cmd_vel_publisher_stops_the_robot(ros_env) -> None:
    teleop = subprocess.Popen([sys.executable, "-c", PUBLISHER], env=ros_env, stdout=subprocess.PIPE, text=True)
    common = (f"bundle:={BUNDLE}", "use_sim_time:=true", "lockstep:=true")
    policy = start(installed_exe("wow_orin_policy", "policy_node"), ros_env, *common)
    gt = GroundTruth()
    sim = None
    try:
        assert teleop.stdout.readline().strip() == "publishing"
        deadline = time.monotonic() + 60
        while gt.node.count_publishers("/joint_commands") < 1:  # the policy first: it misses no state
            assert policy.poll() is None and time.monotonic() < deadline, "policy_node did not come up"
            time.sleep(0.05)
        sim = start(installed_exe("wow_orin_sim", "sim_node"), ros_env, *common, "control_dt:=0.02")
        gt.wait_until(4.0, [policy, sim])  # 1 s ramp, then 3 s of walking at 0.3 m/s
        t_kill = gt.now()
        teleop.send_signal(signal.SIGKILL)
        teleop.wait(timeout=10)
        walking = gt.mean_speed(t_kill - 1.0, t_kill)
        t_timeout = t_kill + TIMEOUT  # the last command came at t_kill or a little before
        gt.wait_until(t_timeout + 2.0, [policy, sim])
        after = gt.mean_speed(t_timeout + 1.0, t_timeout + 2.0)  # the 1 s ending 2 s after the timeout
    finally:
        gt.close()
        out_sim = stop(sim) if sim is not None else ""
        out_pol = stop(policy)
        if teleop.poll() is None:
            teleop.kill()
    print(f"cmd_vel timeout: walking {walking:.3f} m/s, 1 s mean ending 2 s after the timeout {after:.3f} m/s")
    assert walking > 0.15, f"the robot did not follow the command before the kill: {walking:.3f} m/s"
    assert abs(after) < 0.05, f"still moving {after:.3f} m/s 2 s after the cmd_vel timeout"
    warnings = [ln for ln in out_pol.splitlines() if "no /cmd_vel for" in ln]
    assert len(warnings) == 1 and "commanding zero velocity" in warnings[0], out_pol[-3000:]
    assert "Traceback" not in out_pol + out_sim
