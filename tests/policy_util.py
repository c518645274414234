"""Test helpers for the policy runtime: a bundle with a random student, process start/stop,
a client that plays the sim (clock + sensors) and records the node's outputs, hostile model
files (a TorchScript student and a pickle that write a file, a YAML alias bomb)."""

from __future__ import annotations

import contextlib
import os
import subprocess
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import rclpy
import torch
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float32MultiArray, String
from std_srvs.srv import SetBool

from wow_orin_description import load_robot
from wow_orin_policy.bundle import write_bundle
from wow_orin_policy.networks import ACTION_DIM, DeployableStudent
from wow_orin_policy.observation import OBS_DIM, ObservationConfig

DESIGN = (0.31, 0.36)
INSTALL = Path(__file__).resolve().parents[1] / "install"
ROBOT = load_robot()
RELIABLE = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
SIM_DT = 0.005  # the sim's step: /clock and sensors
CONTROL_DT = 0.02  # the test bundles' control period (make_bundle)


def make_student(seed: int = 0) -> DeployableStudent:
    torch.manual_seed(seed)
    return DeployableStudent(OBS_DIM, [32, 16], 32, [32])


def make_bundle(out: Path, seed: int = 0, action_scale: float = 0.1, extra: dict | None = None,
                student: DeployableStudent | None = None) -> Path:
    """A complete bundle around a randomly initialised student (small actions: it stands a while)."""
    out.mkdir(parents=True, exist_ok=True)
    teacher = out.parent / f"teacher_{seed}.pt"
    torch.save({"actor_state_dict": {}, "critic_state_dict": {}, "iter": 0}, teacher)
    return write_bundle(out, *DESIGN, "locomotion", seed, student or make_student(seed), teacher, action_scale, 5.0,
                        CONTROL_DT, ObservationConfig(), {"best_fitness": 1.0}, extra=extra)


def start(exe: str, env: dict[str, str], *params: str) -> subprocess.Popen:
    args = [exe, "--ros-args"]
    for p in params:
        args += ["-p", p]
    return subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def stop(proc: subprocess.Popen) -> str:
    """SIGINT, then SIGKILL; the process's output."""
    if proc.poll() is None:
        proc.send_signal(2)
    try:
        out, _ = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out or ""


class WritesAFile(torch.nn.Module):
    """A TorchScript student whose reset() and forward() write `marker` (torch.save runs
    inside TorchScript): loading it the old way wrote the file during validation."""

    def __init__(self, marker: str) -> None:
        super().__init__()
        self.marker = marker
        self.actions = ACTION_DIM  # an attribute: TorchScript cannot close over a global

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        torch.save(x, self.marker)
        return torch.cat([x[:, :self.actions], x[:, :3]], dim=1)

    @torch.jit.export
    def reset(self) -> None:
        torch.save(torch.zeros(1), self.marker)


class PicklePayload:
    """A pickle that runs a shell command when unpickled."""

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


ALIAS_BOMB = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{chr(98 + i)}: &{chr(98 + i)} [*{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, "
    f"*{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}]\n" for i in range(8)
) + "joint_names: *i\n"


def _t(sec: float) -> Time:
    ns = round(sec * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _sec(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


class Client:
    """Records the policy node's outputs; can play the sim (clock + sensors)."""

    def __init__(self, hardware_mode: str | None = "active", clock: bool = True) -> None:
        """`clock=False` beside a real sim_node: it refuses to start next to another /clock."""
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = n = Node("policy_test_client", context=self.ctx)
        self.lock = threading.Lock()
        self.js_edit: Callable[[JointState], None] | None = None  # changes each played sample
        self.imu_edit: Callable[[Imu], None] | None = None
        self.odom: list[Odometry] = []
        n.create_subscription(Odometry, "/odom/estimate", lambda m: self._add(self.odom, m), RELIABLE)
        self.cmds: list[JointState] = []
        self.obs: list[np.ndarray] = []
        self.diag: list[dict[str, str]] = []
        self.t = 0.0  # sim time played so far
        n.create_subscription(JointState, "/joint_commands", lambda m: self._add(self.cmds, m), RELIABLE)
        n.create_subscription(Float32MultiArray, "/policy_node/observation",
                              lambda m: self._add(self.obs, np.array(m.data, dtype=np.float32)), RELIABLE)
        n.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, RELIABLE)
        self.pub_clock = n.create_publisher(Clock, "/clock", 10) if clock else None
        self.pub_js = n.create_publisher(JointState, "/joint_states", qos_profile_sensor_data)
        self.pub_imu = n.create_publisher(Imu, "/imu/data", qos_profile_sensor_data)
        self.enable = n.create_client(SetBool, "/policy_node/enable")
        self.pose = ROBOT.default_pose(*DESIGN)  # the pose the played sensors report
        # As the sim does: the commanded node is always active (the activation contract).
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub_mode = n.create_publisher(String, "/hardware_mode", latched)
        if hardware_mode is not None:
            self.pub_mode.publish(String(data=hardware_mode))
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(n)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _add(self, lst: list, item) -> None:
        with self.lock:
            lst.append(item)

    def _on_diag(self, m: DiagnosticArray) -> None:
        for st in m.status:
            if st.name.startswith("wow_orin_policy"):
                self._add(self.diag, {kv.key: kv.value for kv in st.values})

    def wait(self, pred: Callable[[], bool], timeout: float = 30.0, what: str = "") -> None:
        t0 = time.monotonic()
        while not pred():
            if time.monotonic() - t0 > timeout:
                raise AssertionError(f"timed out waiting for {what}")
            time.sleep(0.01)

    def play(self, t: float, sensors: bool = True, nan: bool = False) -> None:
        """One 5 ms sim step: /clock, then the standing robot's sensors stamped t."""
        assert self.pub_clock is not None, "a Client made with clock=False plays no sim"
        self.pub_clock.publish(Clock(clock=_t(t)))
        if not sensors:
            return
        js = JointState(name=ROBOT.joint_names, position=list(self.pose), velocity=[0.0] * 9,
                        effort=[0.0] * 9)
        js.header.stamp = _t(t)
        if self.js_edit is not None:
            self.js_edit(js)
        self.pub_js.publish(js)
        imu = Imu()
        imu.header.stamp = _t(t)
        imu.header.frame_id = "imu_link"
        imu.orientation.w = 1.0
        imu.linear_acceleration.z = float("nan") if nan else 9.81
        if self.imu_edit is not None:
            self.imu_edit(imu)
        self.pub_imu.publish(imu)

    def run(self, seconds: float, sensor_every: int | None = 1, pause: float = 0.002, nan: bool = False,
            paced: bool = False) -> None:
        """Play `seconds` of 5 ms steps from `self.t` on: /clock every step, the sensors every
        `sensor_every` steps (None: silence), `pause` s of wall time per step. `paced`: after
        each control period's steps, wait (at most 2 s, then no more in this call) for the
        node's command of that period (it publishes one every period: hold targets, a policy or
        a damping command), so that a node starved of CPU is not left behind by the clock and
        its sensor queues (the last 5 samples) never drop one: bounds stated in sim time, and
        single hostile samples, then hold under load."""
        per_period = round(CONTROL_DT / SIM_DT)
        heard = len(self.cmds)
        for k in range(round(seconds / SIM_DT)):
            self.t += SIM_DT
            self.play(self.t, sensors=sensor_every is not None and k % sensor_every == 0, nan=nan)
            time.sleep(pause)
            if paced and (k + 1) % per_period == 0:
                t0 = time.monotonic()
                while len(self.cmds) <= heard and time.monotonic() - t0 < 2.0:
                    time.sleep(0.002)
                paced = len(self.cmds) > heard  # a node that sends nothing (waiting) is not waited for
                heard = len(self.cmds)

    def wait_for_node(self) -> None:
        self.wait(lambda: self.pub_js.get_subscription_count() > 0 and self.enable.service_is_ready(), 60, "node")
        time.sleep(0.3)

    def call_enable(self, on: bool) -> SetBool.Response:
        assert self.enable.wait_for_service(timeout_sec=10.0)
        fut = self.enable.call_async(SetBool.Request(data=on))
        self.wait(fut.done, 10.0, "~/enable")
        return fut.result()

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=10.0)
        self.thread.join(timeout=10.0)  # spin has returned: the context may go (a loaded machine)
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


def _is_damping(m: JointState) -> bool:
    return len(m.position) == 0 and len(m.velocity) == 9 and not any(m.velocity)


@contextlib.contextmanager
def in_policy_mode(ros_env, bundle, log: list[str], *params: str):
    """policy_node on this test's /clock (sim time), ramped (0.1 s) into policy mode: yields
    (process, Client); afterwards the node is stopped and its output appended to `log`."""
    proc = start(str(INSTALL / "wow_orin_policy" / "lib" / "wow_orin_policy" / "policy_node"), ros_env,
                 f"bundle:={bundle}", "use_sim_time:=true", "ramp_time:=0.1", *params)
    c = Client()
    try:
        c.wait_for_node()
        c.run(0.5)
        # The sim plays on while we wait: a pause here past sensor_timeout_steady (1 s of wall
        # time, a loaded machine) would damp the node before the test begins.
        deadline = time.monotonic() + 30.0
        while not any(d["mode"] == "policy" for d in c.diag):
            if time.monotonic() > deadline:
                raise AssertionError("timed out waiting for policy mode")
            c.run(CONTROL_DT)
        yield proc, c
    finally:
        c.close()
        log.append(stop(proc))
