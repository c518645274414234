"""`ros2 run wow_orin_hw hw_node`: the Wow Orin hardware node.

Publishes /joint_states (9 actuated joints, joint side, sensor-data QoS) and /diagnostics;
subscribes /joint_commands (position / velocity targets, effort feed-forward; reliable).
Services (std_srvs/Trigger): ~/idle, ~/damping, ~/activate, ~/emergency_stop, ~/reset,
~/calibrate. A damping request on /joint_commands (the policy and sim convention: names,
EMPTY position, all-zero velocity, effort empty or zero) drops active to damping; the robot
stays there until ~/activate, which is refused while the last command was such a request.

The process runs on `wow_orin_runtime.lifecycle.run_node`: the control loop is the main
thread's work, paced on the steady clock (hardware time does not stop with /clock);
subscriptions, services and diagnostics spin in the executor's thread. Message stamps use
the node clock, so use_sim_time is honoured; the watchdog uses the steady clock, so a
stalled /clock cannot disable it. Every exit (SIGINT, SIGTERM, repeated exceptions in the
loop, a lost bus) goes: stop event -> control loop stopped -> executor shutdown -> every
reachable motor damped, then idle -> node destroyed (buses closed) -> context shutdown.
"""

from __future__ import annotations

import math
import sys
import threading
import time
import traceback
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from wow_orin_description import load_robot
from wow_orin_description.commands import DAMPING, HARDWARE_MODE_TOPIC, CommandError, parse_joint_command
from wow_orin_description.urdf import build_urdf
from wow_orin_hw.a1_protocol import MODE_FOC, MODE_IDLE
from wow_orin_hw.activation import (
    SoftStart,
    activation_refusal,
    cap_targets,
    published_mode,
)
from wow_orin_hw.bus import IO_ERROR
from wow_orin_hw.calibration import (
    CalibrationState,
    compute_offsets,
    wiring_hash,
    write_offsets,
)
from wow_orin_hw.config import BusMap, ConfigError, load_bus_map
from wow_orin_hw.diagnostics import node_diagnostics
from wow_orin_hw.driver import A1Driver
from wow_orin_hw.params import PARAMETERS, HwParams, clip
from wow_orin_hw.realtime import CpuLatencyHold
from wow_orin_hw.safety import Mode, MotorHealth, Safety, SafetyConfig
from wow_orin_hw.transport import TransportError
from wow_orin_hw.trips import StepDetector, TrackingDetector
from wow_orin_hw.usage import USAGE
from wow_orin_runtime.arrival import arrival_age_s
from wow_orin_runtime.lifecycle import ParameterError, run_node

NAN = float("nan")
_DAMPING = "\0damping request"  # _parse_command's marker (never a rejection reason)
MAX_LAG_S = 0.1  # the loop this far behind its schedule re-anchors instead of catching up
START_MEASURE_S = 1.0  # start_mode active: how long to wait for every motor's position
IDLE_PACKETS = 2  # idle cycles at exit (one may be lost on a noisy line)


class HwFault(RuntimeError):
    """The node cannot go on (a lost bus, a control loop that keeps failing): the motors
    are damped, then idle, and the process exits with code 1 after one line."""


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
        self.params = self._read_parameters()  # checked before any port opens
        self.kp, self.kd = list(self.params.kp), list(self.params.kd)
        self.damping_kd = list(self.params.damping_kd)
        self.calibration_pose = list(self.params.calibration_pose)
        self._init_safety()
        busmap = self._open_hardware(self._bus_map())
        self.fatal = ""  # set by the loop: the node cannot go on (HwFault)
        self._cycle_errors = 0  # control cycles in a row that raised
        self._init_command_state()
        self._init_measurements()
        self._init_ros_interfaces()
        assert self.cpu_latency is not None  # _open_hardware opened it
        self.get_logger().info(
            f"hw_node: {len(busmap.buses)} buses from {busmap.source}, "
            f"{self.params.rate_hz:g} Hz, start mode {self.params.start_mode}, "
            f"cpu_dma_latency {self.cpu_latency.status}")

    # --- start-up ----------------------------------------------------------------------
    def _init_safety(self) -> None:
        """The safety state machine, and the soft start's state for start_mode active."""
        start = Mode(self.params.start_mode)
        self.safety = Safety(SafetyConfig(
            watchdog_timeout_s=self.params.watchdog_timeout_s,
            max_consecutive_failures=self.params.max_consecutive_failures,
            temperature_derate_c=self.params.temperature_derate_c,
            temperature_limit_c=self.params.temperature_limit_c,
            derate_factor=self.params.derate_factor,
            joint_limit_margin_rad=self.params.joint_limit_margin_rad,
        ), Mode.DAMPING if start == Mode.ACTIVE else start)
        # start_mode active: measure first (damping), then ramp the gains from the measured
        # pose (`_soft_start`), never a full-stiffness jump before any /joint_commands.
        self._measure_until = math.inf if start != Mode.ACTIVE else -1.0
        # Every entry to active (activation.py); one cycle advances it one period at most.
        self.soft = SoftStart(self.params.soft_start_s, 1.0 / self.params.rate_hz)
        self._commanded = False  # a valid /joint_commands since the soft start began
        self.start_status = "measuring the pose" if start == Mode.ACTIVE else "none"
        self.tau_cap = list(self.params.tau_cap)
        self.steps = StepDetector(self.spec.joints)
        self.tracking = TrackingDetector(self.spec.joints, self.params.tracking_error_rad,
                                         self.params.tracking_error_s)
        # The last cycle's positions (turns resolved), whether each is a recent reading, the
        # last active targets before the torque cap, the last hardware_mode published.
        n = self.spec.num_joints
        self._measured, self._known, self._targets = [NAN] * n, [False] * n, [NAN] * n
        self._hw_mode = ""

    def _bus_map(self) -> BusMap:
        """The bus map from bus_config, with the sub-turn offsets of calibration_file if it
        exists (checked against this bus map); the whole rotor turns are resolved from
        power_on_pose at the first replies (`_resolve_turns`)."""
        self.calibration_file = self.params.calibration_file
        self.calibration = CalibrationState(self.calibration_file, self.params.power_on_pose,
                                            self.params.power_on_tolerance_rad)
        busmap, line = self.calibration.load(
            load_bus_map(self.params.bus_config or None, self.spec), self.spec)
        (self.get_logger().info if self.calibration.pending else self.get_logger().warn)(line)
        return busmap

    def _open_hardware(self, busmap: BusMap) -> BusMap:
        """The emulator (if asked for), the driver and the CPU latency hold; whatever opened
        is closed again if the rest fails. Returns the bus map the driver uses."""
        self.emulator = None
        self.driver: A1Driver | None = None
        self.cpu_latency: CpuLatencyHold | None = None
        try:
            if self.params.emulate:
                from wow_orin_hw.emulator import Emulator

                self.emulator = Emulator(busmap, self.params.emulator_state_file or None,
                                         self.params.emulator_control_file or None).start()
                busmap = self.emulator.host_bus_map()
            self.driver = A1Driver(busmap, self.spec)
            self.cpu_latency = CpuLatencyHold(self.params.cpu_dma_latency_us)
        except BaseException:
            self._close_hardware()
            raise
        return busmap

    @property
    def _live_driver(self) -> A1Driver:
        """The driver, between _open_hardware and _close_hardware (when the node runs)."""
        assert self.driver is not None, "the hardware is closed"
        return self.driver

    def _init_command_state(self) -> None:
        """The targets (the default pose until the first /joint_commands) and the counts of
        rejected commands and damping requests."""
        n = self.spec.num_joints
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

    def _init_measurements(self) -> None:
        """Loop timing windows and the last feedback per motor (diagnostics, calibration)."""
        n = self.spec.num_joints
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.loop_period: list[float] = []
        self.cycle_cpu: list[float] = []
        self.cycle_wall: list[float] = []
        self._last_tick = 0.0
        self.last_feedback_ok = [False] * n
        self.temperature = [NAN] * n
        self.merror = [0] * n

    def _init_ros_interfaces(self) -> None:
        """Publishers, the /joint_commands subscription, the services and the diagnostics
        timer. The control loop is the main thread's (`run`): these spin in the executor's
        thread, so a slow bus (timeouts) never keeps them waiting."""
        self._lock = threading.Lock()  # guards self.safety across those threads
        self.pub_js = self.create_publisher(JointState, "joint_states", qos_profile_sensor_data)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub_description = self.create_publisher(String, "robot_description", latched)
        self.pub_description.publish(String(data=build_urdf(self.params.thigh, self.params.shin)))
        self.pub_mode = self.create_publisher(String, HARDWARE_MODE_TOPIC, latched)
        self._publish_mode()
        # rclpy passes (msg, MessageInfo) to a two-argument callback; its stub knows one.
        self.create_subscription(JointState, "joint_commands", self.on_command,  # type: ignore[arg-type]
                                 QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        for name, fn in (("~/idle", lambda: self._request(Mode.IDLE)),
                         ("~/damping", lambda: self._request(Mode.DAMPING)),
                         ("~/activate", lambda: self._request(Mode.ACTIVE)),
                         ("~/emergency_stop", self._estop),
                         ("~/reset", self.safety.reset),
                         ("~/calibrate", self._calibrate)):
            self.create_service(Trigger, name, self._trigger(fn))
        if self.params.diagnostics_rate_hz > 0:
            self.create_timer(1.0 / self.params.diagnostics_rate_hz, self.publish_diagnostics,
                              clock=self.steady)

    # --- parameters --------------------------------------------------------------------
    def _read_parameters(self) -> HwParams:
        """Typed by the table (a wrong type or bound is one line naming the parameter; an
        override the node does not declare is refused), then checked as a whole by
        HwParams.check. Every run-time change is refused as read-only."""
        v = PARAMETERS.declare_all(self, defaults={"bus_config": _default_bus_config()})
        values: dict[str, Any] = {k: tuple(x) if isinstance(x, list) else x for k, x in v.items()}
        params = HwParams(**values).check(self.spec)
        PARAMETERS.attach(self)
        return params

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
        """A mode change (under the lock); every entry to active is the activation contract:
        refused on an unknown or out-of-limit pose, else the soft start from that pose."""
        if mode == Mode.ACTIVE:
            if self.last_was_damping_request:
                return False, "the last /joint_commands was a damping request: send commands first"
            if self.safety.mode == Mode.ACTIVE:
                return True, "mode active (already)"
            cal = self.calibration
            why = cal.refusal or ("the rotor turns are not resolved yet" if cal.pending else "")
            if why := why or activation_refusal(self.spec.joints, self._measured, self._known,
                                                self.params.joint_limit_margin_rad):
                return False, f"activation refused: {why}"
        ok, msg = self.safety.request(mode, self._command_fresh())
        if ok and mode == Mode.ACTIVE:
            self.soft.begin(self._now(), self._measured, self.spec.joints)
            self.tracking.reset()
        return ok, msg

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
        driver = self._live_driver
        assert self.spec.a1 is not None, "a robot driven by A1 motors"
        q_out = [d.joint_to_output(driver.joint_state(i)[0], 0.0, 0.0, 0.0, 0.0)[0]
                 for i, d in enumerate(driver.drives)]  # the motor output angles
        offsets = compute_offsets(driver.drives, q_out, self.calibration_pose)
        path = write_offsets(self.calibration_file, offsets, self.calibration_pose, self.names,
                             wiring_hash(driver.busmap, self.spec), self.spec.a1.gear_ratio)
        driver.set_offsets(offsets)
        self.steps.reset()  # every reading moves on purpose
        self.calibration.calibrated(path)
        return True, f"offsets written to {path}"

    # --- input -------------------------------------------------------------------------
    def _now(self) -> float:
        return time.monotonic()

    def on_command(self, msg: JointState, info: dict[str, Any]) -> None:
        """`info` is rclpy's MessageInfo: the watchdog counts from the command's arrival."""
        try:
            why = self._parse_command(msg, arrival_age_s(info))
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

    def _parse_command(self, msg: JointState, age_s: float = 0.0) -> str:
        """"" for a good command (now the targets), _DAMPING, or the reason for rejecting it
        (the contract: wow_orin_description.commands; unnamed joints keep their targets)."""
        try:
            cmd = parse_joint_command(self.names, msg.name, msg.position, msg.velocity, msg.effort)
        except CommandError as e:
            return str(e)
        if cmd is DAMPING:
            return _DAMPING
        named = cmd.mask.tolist()
        self.cmd_q = [new if m else old for new, m, old in zip(cmd.position.tolist(), named, self.cmd_q, strict=True)]
        self.cmd_dq = [new if m else old for new, m, old in zip(cmd.velocity.tolist(), named, self.cmd_dq, strict=True)]
        self.cmd_tau = [new if m else old for new, m, old in zip(cmd.effort.tolist(), named, self.cmd_tau, strict=True)]
        self.cmd_time = self._now() - age_s
        self.last_was_damping_request = False
        self._commanded = True
        return ""

    # --- control loop ------------------------------------------------------------------
    def run(self, stop: threading.Event) -> None:
        """The control loop (run_node's work): one cycle per period on the steady clock
        until `stop`; raises HwFault when the node cannot go on."""
        period = 1.0 / self.params.rate_hz
        deadline = time.monotonic()
        while not stop.is_set():
            self.tick()
            if self.fatal:
                raise HwFault(self.fatal)
            deadline += period
            delay = deadline - time.monotonic()
            if delay > 0.0:
                stop.wait(delay)
            elif delay < -MAX_LAG_S:
                deadline = time.monotonic()

    def tick(self) -> None:
        now = time.perf_counter()
        if self._last_tick:
            self._window(self.loop_period, now - self._last_tick)
        self._last_tick = now
        try:
            self._cycle()
            self._cycle_errors = 0
        except Exception as e:  # noqa: BLE001 - log one line, go safe, keep running
            self._cycle_errors += 1
            why = f"{type(e).__name__}: {clip(str(e))}"
            self.get_logger().error(f"control cycle failed: {why}")
            self.get_logger().debug(traceback.format_exc())
            with self._lock:
                self.safety._trip(f"internal error: {why}")
            if self._cycle_errors >= self.params.max_consecutive_failures:
                self.fatal = f"the control cycle failed {self._cycle_errors} times in a row ({why})"
        self._flush_events()
        self._publish_mode()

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
            if mode != Mode.ACTIVE:
                self.soft.end()  # a soft start ends with the active mode
            elif self.soft.alpha < 1.0:
                self._soft_start()
        scale = getattr(self, "_scale", [1.0] * n)
        zero = [0.0] * n
        driver = self._live_driver
        started = self._now()
        if mode != Mode.ACTIVE:
            r = driver.cycle(MODE_IDLE if mode == Mode.IDLE else MODE_FOC, zero, zero, zero,
                             zero, zero if mode == Mode.IDLE else self.damping_kd)
        else:
            r = driver.cycle(MODE_FOC, *self._active_command(scale))
        self._window(self.cycle_cpu, r.cpu_s)
        self._window(self.cycle_wall, r.wall_s)
        replied = [fb is not None for fb in r.feedback]
        position = self._resolve_turns(r.position, replied) if self.calibration.pending else r.position
        health = []
        for i, (j, fb) in enumerate(zip(joints, r.feedback, strict=True)):
            self.last_feedback_ok[i] = fb is not None
            if fb is not None:
                self.temperature[i] = float(fb.temperature)
                self.merror[i] = fb.error
            health.append(MotorHealth(j.name, fb is not None, self.temperature[i], self.merror[i],
                                      driver.failed_cycles(i),
                                      position[i], j.lower, j.upper))
        limit = self.params.max_consecutive_failures
        self._measured = list(position)
        self._known = [math.isfinite(q) and h.consecutive_failures < limit
                       for q, h in zip(position, health, strict=True)]
        detected = self._detect(mode, position, replied, started)
        with self._lock:
            self._scale = s.update(self._now() - self.cmd_time, health, detected)
        if self._measure_until != math.inf:
            self._start_active(position, replied)
        self._lost_bus()
        msg = JointState()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.name = list(self.names)
        msg.position, msg.velocity, msg.effort = list(position), r.velocity, r.effort
        self.pub_js.publish(msg)

    def _active_command(self, scale: list[float]) -> tuple[list[float], ...]:
        """(q, dq, tau, kp, kd) of an active cycle: the commands within the joint limits and
        the torque cap, blended and ramped by the soft start, then each target clamped so
        no packet commands a PD torque beyond tau_cap at the measured pose."""
        joints = self.spec.joints
        q = [min(max(x, j.lower), j.upper) for x, j in zip(self.cmd_q, joints, strict=True)]
        dq = [min(max(x, -j.velocity_limit), j.velocity_limit)
              for x, j in zip(self.cmd_dq, joints, strict=True)]
        tau = [min(max(x * k, -cap), cap)
               for x, k, cap in zip(self.cmd_tau, scale, self.tau_cap, strict=True)]
        kp, kd = self.soft.gains([x * k for x, k in zip(self.kp, scale, strict=True)], self.kd,
                                 self.damping_kd)
        self._targets = self.soft.targets(q)
        return cap_targets(self._targets, self._measured, kp, tau, self.tau_cap), dq, tau, kp, kd

    def _detect(self, mode: Mode, position: list[float], replied: list[bool],
                started: float) -> list[str]:
        """This cycle's trips (trips.py): position steps beyond the motor in any mode (the
        readings sampled between `started` and now), and tracking errors once the soft start
        is done."""
        now = self._now()
        faults = self.steps.update(now, position, replied, started)
        if mode == Mode.ACTIVE and self.soft.alpha >= 1.0:
            faults += self.tracking.update(now, self._targets, position)
        else:
            self.tracking.reset()
        return faults

    def _resolve_turns(self, position: list[float], replied: list[bool]) -> list[float]:
        """The rotor turns and the power-on check, once every motor replied (calibration.py)."""
        driver = self._live_driver
        offsets, resolved, line = self.calibration.resolve(driver.drives, position, replied)
        if offsets is not None:
            driver.set_offsets(offsets)
            (self.get_logger().error if self.calibration.refusal else self.get_logger().info)(line)
        return resolved

    def _start_active(self, position: list[float], replied: list[bool]) -> None:
        """start_mode active, after a damping cycle: hold the measured pose and enter active
        through the activation contract, or refuse (stay in damping) if the pose is not
        known and within the limits in time."""
        now = self._now()
        if self._measure_until < 0.0:
            self._measure_until = now + START_MEASURE_S
        bad = self.calibration.refusal or activation_refusal(
            self.spec.joints, position, replied, self.params.joint_limit_margin_rad)
        if bad and now < self._measure_until and not self.calibration.refusal:
            return
        self._measure_until = math.inf
        with self._lock:
            ok, why = False, bad
            if not bad:
                self.cmd_q = [min(max(q, j.lower), j.upper)
                              for q, j in zip(position, self.spec.joints, strict=True)]
                self.cmd_dq, self.cmd_tau = [0.0] * len(position), [0.0] * len(position)
                self.cmd_time, self._commanded = now, False
                ok, why = self._request(Mode.ACTIVE)
            self.start_status = "soft start from the measured pose" if ok else f"refused: {why}"
            if not ok:
                self.safety.refuse(f"refused start_mode active: {why}")
        if ok:
            self.get_logger().info(f"start_mode active: holding the measured pose, gains "
                                   f"ramped over {self.params.soft_start_s:g} s")
        else:
            self.get_logger().error(f"start_mode active refused: {why}; staying in damping")

    def _soft_start(self) -> None:
        """The gain ramp (under the lock): until the first /joint_commands of a start_mode
        active start the held pose is the command, so the watchdog counts from the ramp's end."""
        now = self._now()
        if self.soft.advance(now) >= 1.0 and self.start_status.startswith("soft start from"):
            self.start_status = "soft start done"
        if not self._commanded:
            self.cmd_time = now

    def _publish_mode(self) -> None:
        """hardware_mode (latched), on every change."""
        s = self.safety
        with self._lock:
            mode = published_mode(s.mode.value, self.soft.alpha, s.fault or self.calibration.refusal,
                                  s.estop, s.reason)
        if mode != self._hw_mode:
            self._hw_mode = mode
            self.pub_mode.publish(String(data=mode))

    def _lost_bus(self) -> None:
        """A bus whose every motor failed with I/O errors (the device went away, not a
        silent motor) for max_consecutive_failures cycles: the node cannot go on."""
        limit = self.params.max_consecutive_failures
        for w in self._live_driver.buses.workers:
            stats = list(w.stats.values())
            if stats and all(st.last_outcome == IO_ERROR and st.consecutive_failures >= limit
                             for st in stats):
                self.fatal = f"bus {w.config.name} lost ({clip(stats[0].last_error)})"

    # --- shutdown ------------------------------------------------------------------------
    def stop_motors(self) -> None:
        """Every reachable motor: damping for shutdown_damping_s, then idle (run_node's
        before_destroy: the loop and the executor have stopped, the buses are still open).
        Never raises: the buses must close after it whatever happens."""
        if self.driver is not None:
            self.driver.damp_then_idle(self.damping_kd, self.params.rate_hz,
                                       self.params.shutdown_damping_s, IDLE_PACKETS)

    def _close_hardware(self) -> None:
        try:
            if self.driver is not None:
                self.driver.close()
            if self.cpu_latency is not None:
                self.cpu_latency.release()
        finally:
            if self.emulator is not None:
                self.emulator.stop()
            self.driver = self.cpu_latency = self.emulator = None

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
            self.pub_diag.publish(node_diagnostics(self))
        except Exception as e:  # noqa: BLE001
            self.get_logger().error(f"diagnostics failed: {e!r}")

    def destroy_node(self) -> None:
        try:
            self._close_hardware()
        finally:
            super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    try:
        return run_node("hw_node", HwNode, argv, usage=USAGE, work=lambda node, stop: node.run(stop),
                        errors=(ParameterError, ConfigError, TransportError),
                        before_destroy=lambda node: node.stop_motors())
    except HwFault as e:
        print(f"hw_node: error: {e}; motors damped, then idle", file=sys.stderr, flush=True)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
