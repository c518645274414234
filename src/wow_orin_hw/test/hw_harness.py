"""A test rig: the installed hw_node (and a1_emulator) as subprocesses, a rclpy client.

Waits are bounded polls on observable state (topics, the emulator's state file), never
timing assertions.
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import subprocess
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from wow_orin_description import load_robot

_ROOT_CONFTEST = Path(__file__).resolve().parents[3] / "tests" / "conftest.py"
_spec = importlib.util.spec_from_file_location("_wow_orin_root_conftest", _ROOT_CONFTEST)
_root = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_root)

ROBOT = load_robot()
GEAR = ROBOT.a1.gear_ratio
ROOT = Path(__file__).resolve().parents[3]
INSTALL = ROOT / "install"


def installed_exe(exe: str, pkg: str = "wow_orin_hw") -> str:
    """Path of a node executable as `ros2 run <pkg> <exe>` would run it."""
    path = INSTALL / pkg / "lib" / pkg / exe
    if not path.exists():
        raise AssertionError(f"{path} missing: run scripts/setup.sh (colcon build) first")
    return str(path)


def domain_env(key: str) -> dict[str, str]:
    """Own ROS_DOMAIN_ID per test (or module), DDS discovery on localhost only."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(_root.ros_domain_id(key))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE",
                                                          "LOCALHOST")
    env["PYTHONUNBUFFERED"] = "1"
    return env


class Rig:
    """hw_node against emulated motors, and a client node.

    emulator: "process" (the a1_emulator executable, ptys), "node" (inside hw_node,
    emulate:=true, e.g. python-can virtual) or "test" (this process: `self.emu`, which can
    also unplug a bus). `control`: motor states/faults in effect before hw_node starts.
    `node_cmd` replaces the installed executable (e.g. a fault-injecting wrapper);
    `client=False` skips the rclpy client (signals at start-up).
    """

    def __init__(self, tmp: Path, env: dict[str, str], busmap: dict[str, Any],
                 params: dict[str, Any], emulator_process: bool = True, *,
                 emulator: str | None = None, control: dict[str, dict[str, Any]] | None = None,
                 node_cmd: list[str] | None = None, client: bool = True) -> None:
        emulator = emulator or ("process" if emulator_process else "node")
        self.tmp = tmp
        self.env = env
        self.busmap = busmap
        self.state_file = tmp / "emu_state.json"
        self.control_file = tmp / "emu_control.json"
        self.control_seq = 0
        self.procs: list[subprocess.Popen] = []
        self.logs: list[Path] = []
        self.emu = None
        self.ctx = None
        (tmp / "bus.yaml").write_text(yaml.safe_dump(busmap))
        self.write_control(self.frozen(control or {}))
        node_bus = tmp / "bus.yaml"
        if emulator == "process":
            node_bus = tmp / "host_bus.yaml"
            self._spawn("emulator", [installed_exe("a1_emulator"), "--bus-config",
                                     str(tmp / "bus.yaml"), "--write-bus-config",
                                     str(node_bus), "--state-file", str(self.state_file),
                                     "--control-file", str(self.control_file), "--frozen"])
            self._until_file(node_bus)
            seq = self.control_seq
            self._until(lambda: self.emu_state()["control_seq"] == seq, "emulator control")
        elif emulator == "test":
            from wow_orin_hw.config import parse_bus_map
            from wow_orin_hw.emulator import Emulator

            self.emu = Emulator(parse_bus_map(busmap), str(self.state_file),
                                str(self.control_file), frozen=True).start()
            node_bus = tmp / "host_bus.yaml"
            self.emu.host_bus_map().dump(node_bus)
        else:
            params = {**params, "emulate": True, "emulator_state_file": str(self.state_file),
                      "emulator_control_file": str(self.control_file)}
        params = {"bus_config": str(node_bus), **params}
        args = [*(node_cmd or [installed_exe("hw_node")]), "--ros-args"]
        for k, v in params.items():
            args += ["-p", f"{k}:={json.dumps(v) if isinstance(v, bool | list) else v}"]
        self._spawn("hw_node", args)
        self.node_proc = self.procs[-1]
        if client:
            self._client()

    def _client(self) -> None:
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("hw_test_client", context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.joint_state: JointState | None = None
        self.controller: dict[str, str] = {}
        self.motors: dict[str, dict[str, str]] = {}
        self.node.create_subscription(JointState, "/joint_states", self._on_js,
                                      qos_profile_sensor_data)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)
        self.hardware_modes: list[str] = []  # every value heard on /hardware_mode, in order
        self.node.create_subscription(
            String, "/hardware_mode", lambda m: self.hardware_modes.append(m.data),
            QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.pub = self.node.create_publisher(
            JointState, "/joint_commands",
            QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.clients = {name: self.node.create_client(Trigger, f"/hw_node/{name}")
                        for name in ("idle", "damping", "activate", "emergency_stop",
                                     "reset", "calibrate")}
        self.streaming = False
        self.command = (ROBOT.default_pose(), [0.0] * ROBOT.num_joints, [0.0] * ROBOT.num_joints)
        # The 50 Hz command stream runs on its own thread, so a test's own pauses (a file read,
        # a service wait, a loaded CPU) never read as a dead policy to the node's watchdog.
        self._stop_stream = threading.Event()
        self._streamer = threading.Thread(target=self._stream, name="joint_commands", daemon=True)
        self._streamer.start()

    def _stream(self) -> None:
        while not self._stop_stream.wait(0.02):
            if self.streaming:
                self.publish_command()

    # --- processes ---------------------------------------------------------------------
    def _spawn(self, name: str, args: list[str]) -> None:
        log = self.tmp / f"{name}.log"
        self.logs.append(log)
        self.procs.append(subprocess.Popen(args, env=self.env, stdout=log.open("w"),
                                           stderr=subprocess.STDOUT))

    def _until(self, pred: Callable[[], bool], what: str, timeout: float = 30.0) -> None:
        end = time.monotonic() + timeout
        while not pred():
            if time.monotonic() > end:
                raise AssertionError(f"timed out waiting for {what}\n{self.log_text()}")
            time.sleep(0.02)

    def node_log(self) -> str:
        return (self.tmp / "hw_node.log").read_text()

    def end_node(self, sig: int | None, timeout: float = 20.0) -> tuple[int, str]:
        """Signal hw_node (None: only wait) and return its exit code and output."""
        if sig is not None:
            self.node_proc.send_signal(sig)
        try:
            self.node_proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.node_proc.kill()
            self.node_proc.wait()
            raise AssertionError(f"hw_node did not exit within {timeout} s\n{self.log_text()}") from None
        return self.node_proc.returncode, self.node_log()

    def last_packets(self, keys: list[str] | None = None, timeout: float = 10.0) -> dict[str, str]:
        """After hw_node exited: per motor its last commands as letters (oldest first):
        A active (FOC, K_P > 0), D damping (FOC, K_P = 0, K_W > 0), Z zero-gain FOC, I idle.
        Waits until the state file holds the final idle packets (it is written every 20 ms)."""
        keys = keys or self.motor_keys()

        def pattern(m: dict[str, Any]) -> str:
            return "".join(packet_letter(c) for c in m["history"])

        def settled() -> bool:
            m = self.emu_state()["motors"]
            return all(pattern(m[k]).endswith("I") or not m[k]["history"] for k in keys)

        end = time.monotonic() + timeout
        while not settled() and time.monotonic() < end:
            time.sleep(0.05)
        time.sleep(0.1)  # one more state write: nothing came after the idle packets
        m = self.emu_state()["motors"]
        return {k: pattern(m[k]) for k in keys}

    def _until_file(self, path: Path, timeout: float = 30.0) -> None:
        end = time.monotonic() + timeout
        while not path.exists():
            if time.monotonic() > end or any(p.poll() is not None for p in self.procs):
                raise AssertionError(f"{path} never appeared\n{self.log_text()}")
            time.sleep(0.05)

    def log_text(self) -> str:
        return "\n".join(f"--- {p.name}\n{p.read_text()[-4000:]}" for p in self.logs
                         if p.exists())

    def close(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.terminate()
        for p in self.procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        if self.emu is not None:
            self.emu.stop()
        if self.ctx is not None:
            self._stop_stream.set()
            self._streamer.join(timeout=5)
            self.node.destroy_node()
            self.ex.shutdown()
            rclpy.shutdown(context=self.ctx)

    # --- ROS ---------------------------------------------------------------------------
    def _on_js(self, msg: JointState) -> None:
        self.joint_state = msg

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for s in msg.status:
            values = {kv.key: kv.value for kv in s.values}
            if s.name == "wow_orin_hw: controller":
                self.controller = values
            elif "joint" in values:
                self.motors[values["joint"]] = values

    def publish_command(self) -> None:
        q, dq, tau = self.command
        msg = JointState()
        msg.name = ROBOT.joint_names
        msg.position, msg.velocity, msg.effort = list(q), list(dq), list(tau)
        self.pub.publish(msg)

    def spin(self, seconds: float) -> None:
        self.wait(lambda: False, seconds, "", fail=False)

    def wait(self, pred: Callable[[], bool], timeout: float = 30.0, what: str = "",
             fail: bool = True) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.01)
            try:
                if pred():
                    return
            except (KeyError, TypeError, ValueError, IndexError, AttributeError):
                pass
            dead = [p for p in self.procs if p.poll() is not None]
            if dead and fail:
                raise AssertionError(f"a process exited while waiting for {what}\n"
                                     f"{self.log_text()}")
        if fail:
            raise AssertionError(f"timed out waiting for {what}; controller={self.controller}"
                                 f"\n{self.log_text()}")

    def call(self, name: str) -> Trigger.Response:
        client = self.clients[name]
        self.wait(lambda: client.service_is_ready(), 30.0, f"service {name}")
        fut = client.call_async(Trigger.Request())
        self.wait(fut.done, 30.0, f"reply of {name}")
        return fut.result()

    def packets(self, key: str, seen: dict[int, dict[str, Any]]) -> dict[int, dict[str, Any]]:
        """Add the emulator's latest packets of motor `key` to `seen` (by their number `n`):
        polled often enough (64 kept, the state written every 20 ms), none is missed."""
        for c in self.emu_state()["motors"].get(key, {}).get("history", []):
            seen.setdefault(c["n"], c)
        return seen

    def mode(self) -> str:
        return self.controller.get("mode", "")

    def wait_mode(self, mode: str, what: str = "") -> None:
        self.wait(lambda: self.mode() == mode, 30.0, f"mode {mode} {what}")

    def activate(self) -> None:
        """Clear faults, stream commands, go damping -> active."""
        self.set_control({})
        self.streaming = True
        self.wait(lambda: self.joint_state is not None, 30.0, "/joint_states")
        self.call("reset")
        self.wait(lambda: self.call("damping").success and self.call("activate").success,
                  30.0, "activation")
        self.wait_mode("active")

    # --- emulator ----------------------------------------------------------------------
    def write_control(self, motors: dict[str, dict[str, Any]]) -> None:
        self.control_seq += 1
        tmp = self.control_file.with_suffix(".tmp")
        tmp.write_text(json.dumps({"seq": self.control_seq, "motors": motors}))
        os.replace(tmp, self.control_file)

    def frozen(self, motors: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
        return {k: {"frozen": True, **motors.get(k, {})} for k in self.motor_keys()}

    def set_control(self, motors: dict[str, dict[str, Any]]) -> None:
        """Apply faults / states (all motors frozen) and wait until the emulator has them."""
        self.write_control(self.frozen(motors))
        seq = self.control_seq
        self.wait(lambda: self.emu_state()["control_seq"] == seq, 30.0, "emulator control")

    def emu_state(self) -> dict[str, Any]:
        try:
            return json.loads(self.state_file.read_text())
        except (OSError, ValueError):
            return {"control_seq": -1, "motors": {}}

    def motor_keys(self) -> list[str]:
        return [f"{b['name']}/{m['id']}" for b in self.busmap["buses"] for m in b["motors"]]

    def joint_map(self) -> dict[str, tuple[str, int, float]]:
        return joint_map(self.busmap)


def joint_map(busmap: dict[str, Any]) -> dict[str, tuple[str, int, float]]:
    """joint -> (emulator motor key, direction, offset)."""
    return {m["joint"]: (f"{b['name']}/{m['id']}", m.get("direction", 1), m.get("offset", 0.0))
            for b in busmap["buses"] for m in b["motors"]}


def expected_rotor(joint: str, direction: int, offset: float, q: float, dq: float,
                   tau: float, kp: float, kd: float) -> dict[str, float]:
    """Rotor-side command derived here from the table, independently of the driver."""
    r = ROBOT.joint(joint).transmission_ratio
    return {"q": GEAR * (direction * r * q + offset), "dq": GEAR * direction * r * dq,
            "tau": direction * tau / r / GEAR, "kp": kp / r**2 / GEAR**2 / 26.07,
            "kd": kd / r**2 / GEAR**2 * 100.0}


def packet_letter(c: dict[str, float]) -> str:
    """A: active (FOC, K_P > 0), D: damping (FOC, K_P = 0, K_W > 0), Z: FOC without gains,
    I: idle (mode 0)."""
    if c["mode"] == 0:
        return "I"
    if c["kp"] > 0:
        return "A"
    return "D" if c["kd"] > 0 else "Z"


QUANTUM = {"q": 6.2832 / 16384, "dq": 1 / 128, "tau": 1 / 256, "kp": 1 / 2048, "kd": 1 / 1024}


def matches(got: dict[str, float], want: dict[str, float]) -> bool:
    return all(math.isclose(got[k], want[k], abs_tol=QUANTUM[k] * 1.01) for k in want)
