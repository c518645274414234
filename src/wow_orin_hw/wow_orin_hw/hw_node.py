"""`ros2 run wow_orin_hw hw_node`: the Wow Orin hardware node (SPEC §4 topics).

Publishes /joint_states (9 actuated joints, joint side, sensor-data QoS) and /diagnostics;
subscribes /joint_commands (position / velocity targets, effort feed-forward; reliable).
Services (std_srvs/Trigger): ~/idle, ~/damping, ~/activate, ~/emergency_stop, ~/reset,
~/calibrate. A damping request on /joint_commands (the policy and sim convention: names,
EMPTY position, all-zero velocity, effort empty or zero) drops active to damping; the robot
stays there until ~/activate, which is refused while the last command was such a request.
The control loop runs on a steady-clock timer (hardware time does not stop
with /clock); message stamps use the node clock, so use_sim_time is honoured. The
watchdog also uses the steady clock: a stalled /clock must not disable it.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
import traceback
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from wow_orin_description import load_robot
from wow_orin_hw.a1_protocol import MODE_FOC, MODE_IDLE
from wow_orin_hw.calibration import compute_offsets, write_offsets
from wow_orin_hw.config import ConfigError, load_bus_map, load_offsets
from wow_orin_hw.driver import A1Driver
from wow_orin_hw.realtime import CpuLatencyHold
from wow_orin_hw.safety import Mode, MotorHealth, Safety, SafetyConfig
from wow_orin_hw.transport import FAST_PATH, TransportError

NAN = float("nan")
_DAMPING = "\0damping request"  # _parse_command's marker (never a rejection reason)


def _default_bus_config() -> str:
    try:
        from ament_index_python.packages import get_package_share_directory

        p = Path(get_package_share_directory("wow_orin_hw")) / "config" / "buses.yaml"
        if p.exists():
            return str(p)
    except (ImportError, LookupError, ValueError):
        pass
    return ""  # load_bus_map falls back to the copy inside the package


class HwNode(Node):
    def __init__(self) -> None:
        super().__init__("hw_node")
        self.spec = load_robot()
        n = self.spec.num_joints
        p = self.declare_parameter
        p("bus_config", _default_bus_config())
        p("rate_hz", 200.0)
        p("diagnostics_rate_hz", 5.0)
        p("watchdog_timeout_s", 0.1)
        p("max_consecutive_failures", 3)
        p("temperature_derate_c", 70.0)
        p("temperature_limit_c", 85.0)
        p("derate_factor", 0.5)
        p("joint_limit_margin_rad", 0.1)
        p("kp", [j.kp for j in self.spec.joints])
        p("kd", [j.kd for j in self.spec.joints])
        p("damping_kd", [j.kd for j in self.spec.joints])
        p("calibration_file", "")
        p("calibration_pose", self.spec.default_pose())
        p("start_mode", "idle")
        p("emulate", False)  # run an in-process A1 emulator (python-can virtual, demos)
        p("emulator_state_file", "")
        p("emulator_control_file", "")
        # PM QoS wake-up latency bound while the node runs (wow_orin_hw.realtime); -1: leave as is.
        p("cpu_dma_latency_us", 0)
        g = self.get_parameter
        self.kp = self._joint_vector("kp")
        self.kd = self._joint_vector("kd")
        self.damping_kd = self._joint_vector("damping_kd")
        self.calibration_pose = self._joint_vector("calibration_pose")
        self.safety = Safety(SafetyConfig(
            watchdog_timeout_s=g("watchdog_timeout_s").value,
            max_consecutive_failures=g("max_consecutive_failures").value,
            temperature_derate_c=g("temperature_derate_c").value,
            temperature_limit_c=g("temperature_limit_c").value,
            derate_factor=g("derate_factor").value,
            joint_limit_margin_rad=g("joint_limit_margin_rad").value,
        ), Mode(g("start_mode").value))
        busmap = load_bus_map(g("bus_config").value or None, self.spec)
        self.calibration_file = g("calibration_file").value
        if self.calibration_file and Path(self.calibration_file).expanduser().exists():
            busmap = busmap.with_offsets(load_offsets(Path(self.calibration_file).expanduser(),
                                                      self.spec))
            self.get_logger().info(f"zero offsets from {self.calibration_file}")
        self.emulator = None
        if g("emulate").value:
            from wow_orin_hw.emulator import Emulator

            self.emulator = Emulator(busmap, g("emulator_state_file").value or None,
                                     g("emulator_control_file").value or None).start()
            busmap = self.emulator.host_bus_map()
        self.driver = A1Driver(busmap, self.spec)
        self.cpu_latency = CpuLatencyHold(g("cpu_dma_latency_us").value)

        self.names = self.spec.joint_names
        self.index = {name: i for i, name in enumerate(self.names)}
        self.cmd_q = [j.default for j in self.spec.joints]
        self.cmd_dq = [0.0] * n
        self.cmd_tau = [0.0] * n
        self.cmd_time = -math.inf  # steady seconds of the last valid command
        self.rejected = 0
        self.last_reject = ""
        self.damping_requests = 0
        self.last_was_damping_request = False
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.loop_period: list[float] = []
        self.cycle_cpu: list[float] = []
        self.cycle_wall: list[float] = []
        self._last_tick = 0.0
        self.last_feedback_ok = [False] * n
        self.temperature = [NAN] * n
        self.merror = [0] * n

        # The control loop has its own callback group: a slow bus (timeouts) must not keep
        # /joint_commands, services or diagnostics waiting (they run on other threads).
        self._lock = threading.Lock()  # guards self.safety across those threads
        control = MutuallyExclusiveCallbackGroup()
        io = MutuallyExclusiveCallbackGroup()
        self.pub_js = self.create_publisher(JointState, "/joint_states", qos_profile_sensor_data)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(JointState, "/joint_commands", self.on_command,
                                 QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE),
                                 callback_group=io)
        for name, fn in (("~/idle", lambda: self._request(Mode.IDLE)),
                         ("~/damping", lambda: self._request(Mode.DAMPING)),
                         ("~/activate", lambda: self._request(Mode.ACTIVE)),
                         ("~/emergency_stop", self._estop),
                         ("~/reset", self.safety.reset),
                         ("~/calibrate", self._calibrate)):
            self.create_service(Trigger, name, self._trigger(fn), callback_group=io)
        self.create_timer(1.0 / g("rate_hz").value, self.tick, clock=self.steady,
                          callback_group=control)
        self.create_timer(1.0 / g("diagnostics_rate_hz").value, self.publish_diagnostics,
                          clock=self.steady, callback_group=io)
        self.get_logger().info(
            f"hw_node: {len(busmap.buses)} buses from {busmap.source}, "
            f"{g('rate_hz').value:.0f} Hz, mode {self.safety.mode.value}, "
            f"cpu_dma_latency {self.cpu_latency.status}")

    def _joint_vector(self, name: str) -> list[float]:
        v = [float(x) for x in self.get_parameter(name).value]
        if len(v) != self.spec.num_joints or not all(math.isfinite(x) for x in v):
            raise ConfigError(f"parameter {name}: expected {self.spec.num_joints} finite "
                              f"values in joint-table order {self.spec.joint_names}, got {v}")
        return v

    # --- services ----------------------------------------------------------------------
    def _trigger(self, fn):
        def cb(_req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
            try:
                with self._lock:
                    resp.success, resp.message = fn()
            except Exception as e:  # noqa: BLE001 - a service must answer, not crash
                resp.success, resp.message = False, f"error: {e}"
            self._flush_events()
            return resp
        return cb

    def _command_fresh(self) -> bool:
        return self._now() - self.cmd_time <= self.safety.config.watchdog_timeout_s

    def _request(self, mode: Mode) -> tuple[bool, str]:
        if mode == Mode.ACTIVE and self.last_was_damping_request:
            return False, "the last /joint_commands was a damping request: send commands first"
        return self.safety.request(mode, self._command_fresh())

    def _estop(self) -> tuple[bool, str]:
        self.safety.emergency_stop()
        return True, "emergency stop: damping (latched until ~/reset)"

    def _calibrate(self) -> tuple[bool, str]:
        if self.safety.mode == Mode.ACTIVE:
            return False, "calibrate in idle or damping only"
        if not self.calibration_file:
            return False, "parameter calibration_file is empty"
        if not all(self.last_feedback_ok):
            return False, "not every motor replied in the last cycle"
        q_out = [d.joint_to_output(self.driver.joint_state(i)[0], 0.0, 0.0, 0.0, 0.0)[0]
                 for i, d in enumerate(self.driver.drives)]  # the motor output angles
        offsets = compute_offsets(self.driver.drives, q_out, self.calibration_pose)
        path = write_offsets(self.calibration_file, offsets, self.calibration_pose, self.names)
        self.driver.set_offsets(offsets)
        return True, f"offsets written to {path}"

    # --- input -------------------------------------------------------------------------
    def _now(self) -> float:
        return time.monotonic()

    def on_command(self, msg: JointState) -> None:
        try:
            why = self._parse_command(msg)
        except Exception as e:  # noqa: BLE001 - bad input must never crash the node
            why = f"unreadable message: {e!r}"
        if why == _DAMPING:
            with self._lock:
                self.damping_requests += 1
                self.last_was_damping_request = True
                self.safety.command_damping()
            self._flush_events()
        elif why:
            self.rejected += 1
            self.last_reject = why
            self.get_logger().error(f"/joint_commands rejected: {why}")
            with self._lock:
                self.safety.reject_command(why)
            self._flush_events()

    def _parse_command(self, msg: JointState) -> str:
        n = len(self.names)
        names = list(msg.name)
        pos = list(msg.position)
        vel = list(msg.velocity)
        if names and not pos and len(vel) == len(names) and not any(vel) \
                and (not msg.effort or (len(msg.effort) == len(names) and not any(msg.effort))):
            return _DAMPING  # damping request (policy_node.damping_request)
        if not names:
            if len(pos) != n:
                return f"no names and {len(pos)} positions (expected {n} in table order)"
            order = list(range(n))
        else:
            if len(pos) != len(names):
                return f"{len(names)} names but {len(pos)} positions"
            if len(set(names)) != len(names):
                return "duplicate joint names"
            missing = [j for j in self.names if j not in names]
            if missing:
                return f"joints missing: {missing}"
            where = {name: k for k, name in enumerate(names)}
            order = [where[j] for j in self.names]
        eff = list(msg.effort)
        for label, arr in (("velocity", vel), ("effort", eff)):
            if arr and len(arr) != len(pos):
                return f"{len(arr)} {label} values for {len(pos)} positions"
        q = [pos[k] for k in order]
        dq = [vel[k] for k in order] if vel else [0.0] * n
        tau = [eff[k] for k in order] if eff else [0.0] * n
        if not all(math.isfinite(x) for x in (*q, *dq, *tau)):
            return "NaN or inf in the command"
        self.cmd_q, self.cmd_dq, self.cmd_tau = q, dq, tau
        self.cmd_time = self._now()
        self.last_was_damping_request = False
        return ""

    # --- control loop ------------------------------------------------------------------
    def tick(self) -> None:
        now = time.perf_counter()
        if self._last_tick:
            self._window(self.loop_period, now - self._last_tick)
        self._last_tick = now
        try:
            self._cycle()
        except Exception as e:  # noqa: BLE001 - log, go safe, keep running
            self.get_logger().error(f"control cycle failed: {e!r}\n{traceback.format_exc()}")
            with self._lock:
                self.safety._trip(f"internal error: {e!r}")
        self._flush_events()

    @staticmethod
    def _window(buf: list[float], v: float, size: int = 400) -> None:
        buf.append(v)
        if len(buf) > size:
            del buf[: len(buf) - size]

    def _cycle(self) -> None:
        s = self.safety
        joints = self.spec.joints
        n = len(joints)
        with self._lock:
            mode = s.mode
        scale = getattr(self, "_scale", [1.0] * n)
        if mode == Mode.IDLE:
            r = self.driver.cycle(MODE_IDLE, [0.0] * n, [0.0] * n, [0.0] * n, [0.0] * n,
                                  [0.0] * n)
        elif mode == Mode.DAMPING:
            r = self.driver.cycle(MODE_FOC, [0.0] * n, [0.0] * n, [0.0] * n, [0.0] * n,
                                  self.damping_kd)
        else:
            q = [min(max(x, j.lower), j.upper) for x, j in zip(self.cmd_q, joints, strict=True)]
            dq = [min(max(x, -j.velocity_limit), j.velocity_limit)
                  for x, j in zip(self.cmd_dq, joints, strict=True)]
            tau = [min(max(x * k, -j.torque_limit), j.torque_limit)
                   for x, j, k in zip(self.cmd_tau, joints, scale, strict=True)]
            kp = [x * k for x, k in zip(self.kp, scale, strict=True)]
            r = self.driver.cycle(MODE_FOC, q, dq, tau, kp, self.kd)
        self._window(self.cycle_cpu, r.cpu_s)
        self._window(self.cycle_wall, r.wall_s)
        health = []
        for i, (j, fb) in enumerate(zip(joints, r.feedback, strict=True)):
            self.last_feedback_ok[i] = fb is not None
            if fb is not None:
                self.temperature[i] = float(fb.temperature)
                self.merror[i] = fb.error
            health.append(MotorHealth(j.name, fb is not None, self.temperature[i],
                                      self.merror[i],
                                      self.driver.stats(i).consecutive_failures,
                                      r.position[i], j.lower, j.upper))
        with self._lock:
            self._scale = s.update(self._now() - self.cmd_time, health)
        msg = JointState()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.name = list(self.names)
        msg.position, msg.velocity, msg.effort = r.position, r.velocity, r.effort
        self.pub_js.publish(msg)

    def _flush_events(self) -> None:
        with self._lock:
            events = list(self.safety.events)
            self.safety.events.clear()
        for line in events:
            if "-> damping" in line and "requested" not in line and "reset" not in line:
                self.get_logger().error(line)
            else:
                self.get_logger().info(line)

    # --- diagnostics -------------------------------------------------------------------
    def publish_diagnostics(self) -> None:
        try:
            self.pub_diag.publish(self._diagnostics())
        except Exception as e:  # noqa: BLE001
            self.get_logger().error(f"diagnostics failed: {e!r}")

    def _diagnostics(self) -> DiagnosticArray:
        s = self.safety
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()

        def kv(k: str, v: object) -> KeyValue:
            return KeyValue(key=k, value=str(v))

        def stats(xs: list[float]) -> tuple[float, float]:
            return (sum(xs) / len(xs) * 1e3, max(xs) * 1e3) if xs else (NAN, NAN)

        period, cpu, wall = stats(self.loop_period), stats(self.cycle_cpu), stats(self.cycle_wall)
        top = DiagnosticStatus(name="wow_orin_hw: controller", hardware_id="wow_orin")
        faulted = s.fault or s.estop or (s.mode == Mode.DAMPING and not s.reason.startswith(
            ("requested", "reset", "start")))
        top.level = DiagnosticStatus.ERROR if faulted else DiagnosticStatus.OK
        top.message = f"{s.mode.value}: {s.reason}"
        top.values = [kv("mode", s.mode.value), kv("reason", s.reason),
                      kv("fault", s.fault), kv("estop", s.estop), kv("derate", s.derate),
                      kv("cycle", s.cycle), kv("mode_since_cycle", s.mode_since_cycle),
                      kv("fault_cycle", s.fault_cycle),
                      kv("loop_period_mean_ms", f"{period[0]:.3f}"),
                      kv("loop_period_max_ms", f"{period[1]:.3f}"),
                      kv("cycle_wall_mean_ms", f"{wall[0]:.3f}"),
                      kv("cycle_wall_max_ms", f"{wall[1]:.3f}"),
                      kv("driver_cpu_mean_ms", f"{cpu[0]:.3f}"),
                      kv("driver_cpu_max_ms", f"{cpu[1]:.3f}"),
                      kv("command_age_s", f"{self._now() - self.cmd_time:.3f}"),
                      kv("rejected_commands", self.rejected),
                      kv("damping_requests", self.damping_requests),
                      kv("last_rejected", self.last_reject),
                      kv("polling", "single_thread" if self.driver.buses.single_thread else "threads"),
                      kv("exchange", FAST_PATH),
                      kv("cpu_dma_latency", self.cpu_latency.status)]
        arr.status.append(top)
        for i, name in enumerate(self.names):
            bi, mid = self.driver.slots[i]
            bus = self.driver.busmap.buses[bi]
            st = self.driver.stats(i)
            d = DiagnosticStatus(name=f"wow_orin_hw: motor {bus.name}/{mid} ({name})",
                                 hardware_id=f"{bus.name}/{mid}")
            bad = (st.consecutive_failures > 0 or self.merror[i]
                   or self.temperature[i] >= s.config.temperature_derate_c)
            d.level = DiagnosticStatus.WARN if bad else DiagnosticStatus.OK
            d.message = st.last_outcome if not bad else (st.last_error or "derated")
            d.values = [kv("joint", name), kv("bus", bus.name), kv("motor_id", mid),
                        kv("temperature_c", self.temperature[i]), kv("error_flags", self.merror[i]),
                        kv("crc_errors", st.crc_errors), kv("timeouts", st.timeouts),
                        kv("short_packets", st.short_packets),
                        kv("header_errors", st.header_errors),
                        kv("id_mismatches", st.id_mismatches), kv("io_errors", st.io_errors),
                        kv("stray_replies", st.stray_replies), kv("retries", st.retries),
                        kv("ok", st.ok), kv("exchanges", st.exchanges),
                        kv("consecutive_failures", st.consecutive_failures),
                        kv("last_outcome", st.last_outcome), kv("last_error", st.last_error)]
            arr.status.append(d)
        return arr

    def destroy_node(self) -> None:
        try:
            self.driver.close()
            self.cpu_latency.release()
        finally:
            if self.emulator is not None:
                self.emulator.stop()
            super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    # SIGINT ends the node through rclpy's own handler (ExternalShutdownException below), which
    # chains to this no-op: Python's default handler would raise KeyboardInterrupt wherever the
    # main thread is, even half-way through building an rclpy Task (a traceback at exit).
    signal.signal(signal.SIGINT, lambda *_: None)
    rclpy.init(args=argv)
    try:
        node = HwNode()
    except (ConfigError, TransportError) as e:
        print(f"hw_node: {e}", file=sys.stderr, flush=True)
        rclpy.try_shutdown()
        return 2
    executor = MultiThreadedExecutor(num_threads=3)
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
