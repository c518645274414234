"""Test helpers for sim_node: an rclpy client recording its outputs, process start/stop."""

from __future__ import annotations

import subprocess
import threading
import time
from collections.abc import Callable

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_srvs.srv import SetBool, Trigger

from wow_orin_description import load_robot

ROBOT = load_robot()
NAMES = ROBOT.joint_names


def _sec(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


class Client:
    """Subscribes to the node's outputs, records them with wall arrival times."""

    def __init__(self) -> None:
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = Node("sim_node_test_client", context=self.ctx)
        self.lock = threading.Lock()
        self.js: list[tuple[float, float, np.ndarray, np.ndarray, np.ndarray]] = []
        self.imu: list[tuple[float, float]] = []
        self.clock: list[float] = []
        self.diag: list[dict[str, str]] = []
        n = self.node
        # Best effort like the publisher (sensor-data QoS), but a deep queue: a test process
        # descheduled for a few ms on a loaded machine must not drop what it is counting.
        deep = QoSProfile(depth=500, reliability=ReliabilityPolicy.BEST_EFFORT)
        n.create_subscription(JointState, "/joint_states", self._on_js, deep)
        n.create_subscription(Imu, "/imu/data", self._on_imu, deep)
        n.create_subscription(Clock, "/clock", lambda m: self._add(self.clock, _sec(m.clock)),
                              QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
        n.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)
        self.odom: list[Odometry] = []
        n.create_subscription(Odometry, "/odom", lambda m: self._add(self.odom, m), 10)
        self.cmd = n.create_publisher(JointState, "/joint_commands",
                                      QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        self.reset_cli = n.create_client(Trigger, "/sim_node/reset")
        self.push_cli = n.create_client(Trigger, "/sim_node/push")
        self.pause_cli = n.create_client(SetBool, "/sim_node/pause")
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(n)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _add(self, lst: list, item) -> None:
        with self.lock:
            lst.append(item)

    def _on_js(self, m: JointState) -> None:
        self._add(self.js, (time.monotonic(), _sec(m.header.stamp), np.array(m.position),
                            np.array(m.velocity), np.array(m.effort)))

    def _on_imu(self, m: Imu) -> None:
        assert m.header.frame_id == "imu_link"
        self._add(self.imu, (time.monotonic(), _sec(m.header.stamp)))

    def _on_diag(self, m: DiagnosticArray) -> None:
        self._add(self.diag, {kv.key: kv.value for kv in m.status[0].values})

    def wait(self, pred: Callable[[], bool], timeout: float = 20.0) -> None:
        t0 = time.monotonic()
        while not pred():
            if time.monotonic() - t0 > timeout:
                raise AssertionError("timed out waiting for the node")
            time.sleep(0.01)

    def send(self, position, names: list[str] | None = None, velocity=(), effort=()) -> None:
        m = JointState()
        m.name = list(NAMES if names is None else names)
        m.position = [float(x) for x in position]
        m.velocity = [float(x) for x in velocity]
        m.effort = [float(x) for x in effort]
        self.cmd.publish(m)

    def call(self, cli, request):
        assert cli.wait_for_service(timeout_sec=10.0)
        fut = cli.call_async(request)
        self.wait(fut.done, 10.0)
        assert fut.result().success
        return fut.result()

    def reset(self) -> str:
        return self.call(self.reset_cli, Trigger.Request()).message

    def last_js(self) -> tuple[float, float, np.ndarray, np.ndarray, np.ndarray]:
        with self.lock:
            return self.js[-1]

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=10.0)
        self.thread.join(timeout=10.0)  # spin has returned: the context may go (a loaded machine)
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


def _start(exe: str, env: dict[str, str], *params: str) -> subprocess.Popen:
    args = [exe, "--ros-args", "-p", "use_sim_time:=true"]
    for p in params:
        args += ["-p", p]
    return subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _stop(proc: subprocess.Popen) -> str:
    proc.send_signal(2)
    try:
        out, _ = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out
