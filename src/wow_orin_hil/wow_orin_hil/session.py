"""One HIL session: the plant in this process, the real nodes as child processes.

The real hw_node talks to the plant's emulated A1 buses over ptys (a bus map file with the
driver's own wiring, its ports replaced by the ptys), the real imu_node reads the emulated
VN-100's pty, the real policy_node runs the bundle on the plant's /clock. This process's
node (`HilNode`) publishes the plant's /clock, ground-truth /odom and the /cmd_vel
profile, watches `hardware_mode` and hw_node's diagnostics and calls its services.
"""

from __future__ import annotations

import dataclasses
import math
import os
import signal
import subprocess
import tempfile
import threading
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from wow_orin_bringup.demo import executable
from wow_orin_bringup.profiles import Profile
from wow_orin_description.commands import ACTIVE, HARDWARE_MODE_TOPIC
from wow_orin_hil.plant import LATENCY_JOINT, Plant
from wow_orin_hw.config import load_bus_map
from wow_orin_runtime.arrival import arrival_age_s
from wow_orin_sim.engine import Readouts
from wow_orin_sim.sim_node import fill_odom

HIL_REPLY_TIMEOUT_S = 0.02
MAX_IMU_LAG_S = 0.0125  # two and a half hardware periods of plant time
# How long (wall) a tick's command may take from this node to the motors before the clock
# goes on without it (a target hw_node clamps or blends never reads back): at load 9 on the
# 2 cores hw_node sent a command 10 ms (median), 28 ms (p90), 113 ms (p99) after this node heard it.
TARGET_WAIT_S = 0.1
# Between ticks the clock waits for the IMU only this long after the newest command was
# heard (the read-back's TARGET_WAIT_S is shorter): the policy's next tick needs the clock
# to move, and hw_node's steady-clock watchdog (1.0 s) counts meanwhile.
BETWEEN_TICKS_MAX_S = 0.25
HW_CONTROLLER = "wow_orin_hw: controller"
BAG_TOPICS = ("/joint_states", "/imu/data", "/joint_commands", "/cmd_vel", "/odom",
              "/odom/estimate", "/diagnostics", "/hardware_mode", "/clock")


class SessionError(RuntimeError):
    """A node failed to start or exited: one line, the HIL ends."""


def _stamp(sim_t: float) -> Time:
    ns = round(sim_t * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class HilNode(Node):
    """This process's node. The plant's thread (`on_plant_step`, after every step) publishes
    /clock, ground-truth /odom and the demo's /cmd_vel profile on sim time (pushing the
    robot at the profile's push times), and records the ground truth
    `wow_orin_bringup.demo.metrics` reads (fields and `profile` as the demo's recorder, so
    the report has its phases) without a subscription of its own: the emulators' threads
    share this process's GIL.
    It follows hardware_mode and hw_node's diagnostics and keeps the policy's commands
    for the latency figure."""

    plant: Plant  # set where the node owns its plant (hil_plant's make_node); `wow-orin-hil` keeps its own

    def __init__(self, profile: Profile | None, control_dt: float = 0.02) -> None:
        super().__init__("wow_orin_hil")
        self.profile = profile  # the demo's cmd_vel profile (None: /cmd_vel stays zero)
        self.pushes_due = list(profile.push_times()) if profile else []
        self.pushes_done: list[float] = []
        self.push: Callable[[], None] | None = None  # the plant's push, as sim_node's ~/push
        # The policy's period in ns (its timer's, rounded up): its ticks come this far apart.
        self.control_dt_ns = round(control_dt * 1e9)
        self.lock = threading.Lock()
        self.armed = False
        self.t0: float | None = None
        self.sim_t = 0.0
        self.odom: list[tuple] = []
        self.cmd: list[tuple[float, float, float, float]] = []  # (t, vx, yaw rate, vy), as the demo records
        self.power: list[tuple[float, float]] = []
        self.estimate: dict[int, tuple[float, float]] = {}
        self.truth: dict[int, tuple[float, float]] = {}
        self.hw_mode, self.hw_reason = "", ""
        self.modes: list[tuple[float, str]] = []
        self.commands: deque = deque(maxlen=100_000)  # (stamp ns, heard s, latency joint target, arrived s)
        self.clock_wall: dict[int, float] = {}  # sim ns of a /clock -> wall s it was published
        self.watchdog_trips = 0
        self.last_command_s = -math.inf  # stamp of the newest /joint_commands, sim s
        self.last_command_ns = -(2**62)  # ... in ns, as the /clock it was computed at
        self.gating = False  # hold the plant's clock while the policy lags (`policy_gate`)
        self.last_imu_s = -math.inf  # stamp of the newest /imu/data, sim s
        self.imu_gating = True  # ... and while /imu/data lags (lifted by the imu_silent fault)
        # ... and, while active, until the motors carry the newest command: the latency
        # joint's target and when it was heard (`packet_carries` is the plant's read-back).
        self.awaiting: tuple[float, float] | None = None
        self.packet_carries: Callable[[float], bool] | None = None
        self.target_timeouts = 0  # commands the clock went on without (TARGET_WAIT_S)
        self.heard_wall = -math.inf  # steady s the newest command was heard
        self.arrived_wall = -math.inf  # steady s the middleware received it (hw_node's watchdog counts from there)
        self.between_ticks_opens = 0  # tick intervals the clock went on without a fresh IMU sample
        self.between_open = False
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub_clock = self.create_publisher(Clock, "/clock", reliable)
        self.pub_odom = self.create_publisher(Odometry, "/odom", reliable)
        self.pub_cmd = self.create_publisher(Twist, "/cmd_vel", 10)
        self.create_subscription(String, HARDWARE_MODE_TOPIC, self._on_mode, latched)
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, QoSProfile(depth=50))
        self.create_subscription(JointState, "/joint_commands", self._on_command,  # type: ignore[arg-type]
                                 reliable)  # rclpy passes MessageInfo to a 2-argument callback
        self.create_subscription(Imu, "/imu/data", self._on_imu, qos_profile_sensor_data)
        self.hw_services = {name: self.create_client(Trigger, f"/hw_node/{name}")
                            for name in ("activate", "calibrate")}
        # Not `_clock`: that is rclpy Node's own clock (get_clock, timers, parameter events).
        self._clock_msg, self._odom, self._twist = Clock(), Odometry(), Twist()
        self._odom.header.frame_id, self._odom.child_frame_id = "odom", "base_link"

    def arm(self) -> None:
        """The profile's time starts at the next plant step."""
        self.armed = True

    def on_plant_step(self, r: Readouts) -> None:
        t = float(r.time[0])
        stamp = _stamp(t)
        self._clock_msg.clock = stamp
        ns = stamp.sec * 1_000_000_000 + stamp.nanosec
        self.clock_wall[ns] = time.monotonic()
        self.pub_clock.publish(self._clock_msg)
        od = fill_odom(self._odom, r, stamp)
        p, q = od.pose.pose.position, od.pose.pose.orientation
        lv, an = od.twist.twist.linear, od.twist.twist.angular
        self.pub_odom.publish(od)
        vx = vy = wz = 0.0
        push = False
        if self.armed and self.profile is not None:
            with self.lock:
                if self.t0 is None:
                    self.t0 = t
                self.sim_t = t - self.t0
                vx, vy, wz = self.profile.command(self.sim_t)
                gz = -(1 - 2 * (q.x * q.x + q.y * q.y))
                self.cmd.append((self.sim_t, vx, wz, vy))
                self.odom.append((self.sim_t, p.x, p.y, p.z, gz, lv.x, lv.y, an.z))
                self.power.append((self.sim_t, float(abs(r.joint_power[0]).sum())))
                push = bool(self.pushes_due) and self.sim_t >= self.pushes_due[0]
                if push:
                    self.pushes_done.append(self.pushes_due.pop(0))
        if push and self.push is not None:
            self.push()
        self._twist.linear.x, self._twist.linear.y, self._twist.angular.z = vx, vy, wz
        self.pub_cmd.publish(self._twist)

    def _on_mode(self, m: String) -> None:
        self.hw_mode = m.data
        self.modes.append((time.monotonic(), m.data))

    def _on_diag(self, m: DiagnosticArray) -> None:
        for st in m.status:
            if st.name == HW_CONTROLLER:
                reason = next((kv.value for kv in st.values if kv.key == "reason"), "")
                if reason != self.hw_reason and reason.startswith("watchdog"):
                    self.watchdog_trips += 1
                self.hw_reason = reason

    def policy_gate(self, sim_t: float) -> bool:
        """The plant may advance from `sim_t`: no policy yet, or the policy's next tick is
        still ahead (plant time at its newest command's stamp + one policy period) and the
        newest /imu/data is recent. At a tick the clock waits for that tick's command, as
        the sim's lockstep does: a starved policy or imu_node process pauses plant time
        instead of acting late in it (the plant bounds the wait in wall time)."""
        if not self.gating:
            return True
        # The policy's timer keeps its phase, and a command is stamped at or after the tick
        # it answers: the next tick is at or before newest stamp + period, in whole ns as
        # /clock carries them (a hold before the tick would wait for a command never sent).
        tick_due = round(sim_t * 1e9) - self.last_command_ns >= self.control_dt_ns
        if tick_due:
            return False
        imu_lags = self.imu_gating and sim_t - self.last_imu_s > MAX_IMU_LAG_S
        if imu_lags and time.monotonic() - self.heard_wall > BETWEEN_TICKS_MAX_S:
            if not self.between_open:
                self.between_ticks_opens += 1  # once: open until the next command
                self.between_open = True
            return True
        return not imu_lags and not self._target_in_flight()

    def _target_in_flight(self) -> bool:
        """The newest command has not reached the motors yet (hw_node active), for at most
        TARGET_WAIT_S: the plant's next step runs under it, as the sim's lockstep does."""
        pending = self.awaiting
        if pending is None or self.packet_carries is None or self.hw_mode != ACTIVE:
            return False
        q, heard = pending
        if self.packet_carries(q):
            self.awaiting = None
            return False
        if time.monotonic() - heard > TARGET_WAIT_S:
            self.awaiting = None
            self.target_timeouts += 1
            return False
        return True

    def _on_imu(self, m: Imu) -> None:
        self.last_imu_s = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9

    def _on_command(self, m: JointState, info: dict[str, Any]) -> None:
        self.heard_wall, self.between_open = time.monotonic(), False
        self.arrived_wall = self.heard_wall - arrival_age_s(info)
        self.last_command_s = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        self.last_command_ns = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
        if len(m.position) and LATENCY_JOINT in m.name:
            q = m.position[list(m.name).index(LATENCY_JOINT)]
            self.awaiting = (q, self.heard_wall)
            if self.armed:
                self.commands.append((self.last_command_ns, time.monotonic(), q, self.arrived_wall))


def call(rec: Any, service: str, stop: threading.Event, timeout: float = 30.0) -> tuple[bool, str]:
    """Call hw_node's std_srvs/Trigger `service` (the executor spins in another thread)."""
    cli = rec.hw_services[service]
    deadline = time.monotonic() + timeout
    while not cli.wait_for_service(timeout_sec=0.2):
        if time.monotonic() > deadline or stop.is_set():
            raise SessionError(f"hw_node's ~/{service} did not come up within {timeout:g} s")
    fut = cli.call_async(Trigger.Request())
    while not fut.done():
        if time.monotonic() > deadline or stop.is_set():
            raise SessionError(f"hw_node's ~/{service} did not answer within {timeout:g} s")
        time.sleep(0.01)
    res = fut.result()
    return bool(res.success), str(res.message)


class Nodes:
    """The child processes, in their own process groups, logs in `logdir`."""

    def __init__(self, env: dict[str, str], logdir: Path) -> None:
        self.env, self.logdir = env, logdir
        self.procs: dict[str, subprocess.Popen] = {}

    def start(self, name: str, cmd: list[str]) -> subprocess.Popen:
        log = open(self.logdir / f"{name}.log", "w")  # noqa: SIM115 - closed with the process
        p = subprocess.Popen(cmd, env=self.env, stdout=log, stderr=subprocess.STDOUT,
                             process_group=0)
        log.close()
        self.procs[name] = p
        return p

    def check(self) -> None:
        for name, p in self.procs.items():
            if p.poll() is not None and name != "policy_node_killed":
                raise SessionError(f"{name} exited ({p.returncode}): {self.tail(name)}")

    def tail(self, name: str, n: int = 3) -> str:
        try:
            lines = (self.logdir / f"{name}.log").read_text(errors="replace").strip().splitlines()
        except OSError:
            return ""
        return " | ".join(lines[-n:])

    def kill(self, name: str) -> None:
        """SIGKILL (the policy_killed fault): no shutdown path runs."""
        p = self.procs.pop(name)
        p.kill()
        p.wait()
        self.procs[f"{name}_killed"] = p

    def stop(self, name: str, timeout: float = 10.0) -> None:
        p = self.procs.get(name)
        if p is None or p.poll() is not None:
            return
        p.send_signal(signal.SIGINT)
        try:
            p.wait(timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()

    def stop_all(self, names: tuple[str, ...], timeout: float = 10.0) -> None:
        """SIGINT to each at once, then wait for them all (SIGKILL after `timeout`)."""
        live = [self.procs[n] for n in names if n in self.procs and self.procs[n].poll() is None]
        for p in live:
            p.send_signal(signal.SIGINT)
        deadline = time.monotonic() + timeout
        for p in live:
            try:
                p.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()

    def tracebacks(self) -> list[str]:
        return [name for name in self.procs if "Traceback" in
                (self.logdir / f"{name.removesuffix('_killed')}.log").read_text(errors="replace")]


def ros_args(params: dict[str, Any]) -> list[str]:
    out = ["--ros-args"]
    for k, v in params.items():
        text = str(v).lower() if isinstance(v, bool) else str(v)
        out += ["-p", f"{k}:={text}"]
    return out


def host_bus_config(plant: Plant, bus_config: str | None, path: Path) -> Path:
    """The driver's own bus map (its wiring, not the plant's) with the serial ports
    replaced by the plant's ptys, as hw_node's bus_config. The reply timeout is raised to
    HIL_REPLY_TIMEOUT_S: a Python emulator beside the plant on a shared machine misses the
    A1's 2 ms now and then (a real A1 answers in ~0.1 ms)."""
    busmap = load_bus_map(bus_config).with_ports(plant.emulator.ports)
    buses = tuple(dataclasses.replace(b, reply_timeout_s=max(b.reply_timeout_s, HIL_REPLY_TIMEOUT_S))
                  for b in busmap.buses)
    dataclasses.replace(busmap, buses=buses).dump(path)
    return path


def hw_node_cmd(bus_config: Path, calibration: Path, start_mode: str,
                extra: dict[str, Any] | None = None) -> list[str]:
    params = {"bus_config": bus_config, "calibration_file": calibration,
              "start_mode": start_mode, "use_sim_time": True, **(extra or {})}
    return [executable("wow_orin_hw", "hw_node"), *ros_args(params)]


def wait_for(cond, what: str, timeout: float, nodes: Nodes, stop: threading.Event) -> None:
    """Poll `cond()` until true; SessionError on a timeout or a node that exited."""
    deadline = time.monotonic() + timeout
    while not cond():
        nodes.check()
        if stop.is_set():
            raise SessionError("interrupted")
        if time.monotonic() > deadline:
            raise SessionError(f"{what} did not happen within {timeout:g} s")
        time.sleep(0.02)


def temp_dir() -> Path:
    return Path(tempfile.mkdtemp(prefix="wow_orin_hil."))


def state_dir() -> Path:
    base = os.environ.get("XDG_STATE_HOME") or os.path.expanduser("~/.local/state")
    return Path(base) / "wow_orin_hil"


def percentiles_ms(xs: list[float]) -> dict[str, float | None]:
    if not xs:
        return {"p50": None, "p99": None, "max": None, "samples": 0}
    s = sorted(xs)

    def quantile_ms(f: float) -> float:
        return round(1e3 * s[min(len(s) - 1, math.ceil(f * len(s)) - 1)], 3)

    return {"p50": quantile_ms(0.5), "p99": quantile_ms(0.99), "max": round(1e3 * s[-1], 3), "samples": len(s)}
