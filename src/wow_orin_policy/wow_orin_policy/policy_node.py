"""`ros2 run wow_orin_policy policy_node --ros-args -p bundle:=DIR`: the deployed student.

Reads /joint_states and /imu/data (sensor-data QoS) and /cmd_vel, builds o_t with the
training code (`observation.from_messages`), runs the bundle's student (weights from
student.safetensors in the runtime's own network; no model file is ever executed) every
control period of the bundle, publishes /joint_commands (position targets, reliable). A Kalman filter fuses the
student's velocity estimate with the IMU and publishes odom/estimate on every IMU
sample. Runs on the robot: it imports the bundle contract, torch and ROS only.

Modes: waiting (no sensors yet) -> standby (until `hardware_mode` reads active) -> ramping
(current pose -> default pose over `ramp_time`) -> policy (or holding the default pose if
`autostart` is false, until `~/enable`). In standby the node follows the activation contract
of the node it commands: it publishes hold targets at the measured pose (frozen at the pose
where the hardware's soft start began while `hardware_mode` reads ramping), and nothing
before it has heard `hardware_mode` at all; the hardware leaving active (damping, fault,
idle) stops the ramp or the gait and returns to standby.
Any fault -> damping, latched until `~/enable` true (which ramps again): stale sensors,
NaN/inf in any input or in the student's output, a malformed message, tilt beyond
`max_tilt`. Stale means no /joint_states or /imu/data for longer than `sensor_timeout`
(default 0.1 s: 5 periods at 50 Hz; at most 0.5 s): a sample a few control periods late
(a loaded machine delivers some 20-30 ms late) keeps the policy running on the latest
sample, and silence longer than the timeout damps at the next control tick, so within
`sensor_timeout` + two periods of the last sample; on the steady clock, silence longer than
`sensor_timeout_steady` damps too (under use_sim_time a dead sim stops the node clock and its
timer). `/cmd_vel` silent for `cmd_vel_timeout` becomes a zero command (one warning). No ramp
starts from a measured pose beyond the joint limits by more than the joint table's margin.
Damping is published as the damping request the sim and
hardware nodes understand (`damping_request`): names, EMPTY position, ZERO velocity. The
reason goes to /diagnostics and the log.

Timing: a timer on the node clock (so `use_sim_time` follows the sim's /clock), or with
`lockstep:=true` (for the sim's lockstep mode) one step per sensor pair stamped at the next
control tick, so each step sees exactly the state the command answers.
"""

from __future__ import annotations

import math
import sys
import time
from enum import Enum

import numpy as np
import torch
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType, JumpThreshold, TimeJump
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float32MultiArray, String
from std_srvs.srv import SetBool

from wow_orin_description import commands, load_robot
from wow_orin_policy import observation as obs_lib
from wow_orin_policy.bundle import BundleError, load_bundle
from wow_orin_policy.estimator import VelocityFilter
from wow_orin_policy.fault_log import ThrottledFaultLog
from wow_orin_policy.networks import ACTION_DIM
from wow_orin_policy.node_parameters import PARAMETERS, USAGE
from wow_orin_policy.sensor_watch import STEADY_WATCH_S, SteadySensorWatch
from wow_orin_runtime.argtypes import short
from wow_orin_runtime.lifecycle import ParameterError, run_node

DIAG_PERIOD_S = 0.5
CLOCK_BACK = ("the node clock jumped back (another /clock publisher in this domain? a bag looping?): "
              "sensor ages and stamps are judged on it")
LOG_EVERY_S = 5.0  # the same fault is logged again after this long (a new one at once)
_show = short  # a value for the log: abbreviated, never formatted whole


class Mode(Enum):
    WAITING = "waiting for sensors"
    STANDBY = "waiting for the hardware to be active"
    RAMPING = "ramping to the default pose"
    HOLDING = "holding the default pose"
    POLICY = "policy"
    DAMPING = "damping"


def damping_request(names: list[str]) -> JointState:
    """The damped-safe-state command of the /joint_commands contract (wow_orin_description.commands)."""
    fields = commands.damping_request(names)
    return JointState(name=fields["name"], position=fields["position"], velocity=fields["velocity"],
                      effort=fields["effort"])


def _stamp_s(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _finite(*xs: float) -> bool:
    return all(math.isfinite(x) for x in xs)


class PolicyNode(Node):
    """The student on the robot's topics, with the safety state machine."""

    def __init__(self) -> None:
        super().__init__("policy_node")
        self.params = self._read_parameters()
        self.bundle = load_bundle(self.params["bundle"])
        b = self.bundle
        for note in b.notes:
            self.get_logger().warn(note)
        self.names = list(b.joint_names)
        self.student = b.student
        self.dt = b.control_dt
        self.cfg = b.observation
        self.filter = VelocityFilter(b.estimator["process_noise_acc"], b.estimator["measurement_noise_vel"],
                                     b.estimator["initial_std"])
        self.mode = Mode.WAITING
        self.reason = ""
        self.input_fault = ""
        self.js: JointState | None = None
        self.imu: Imu | None = None
        self.rx_js = self.rx_imu = -math.inf  # node clock at receipt
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.rx_js_steady = self.rx_imu_steady = -math.inf  # steady clock at receipt
        self.steady_watch = SteadySensorWatch(self.params["sensor_timeout_steady"])
        self.command = np.zeros(3)
        self.rx_cmd = -math.inf  # node clock of the last good /cmd_vel
        self.cmd_timed_out = False
        self.fault_log = ThrottledFaultLog(lambda text: self.get_logger().warn(f"{self.mode.value}: {text}"),
                                           LOG_EVERY_S)
        self._watch_clock_jumps()
        robot = load_robot()
        self.lower = np.array([robot.joint(n).lower for n in self.names])
        self.upper = np.array([robot.joint(n).upper for n in self.names])
        self.margin = robot.joint_limit_margin_rad
        self.gyro_range = robot.sensors.gyro_range_rad_s
        self.accel_range = robot.sensors.accel_range_mps2
        self.last_action = np.zeros(ACTION_DIM)
        self.t_enable = 0.0
        self.ramp_from = b.default_pose.copy()
        self.ramp_t0 = 0.0
        self.enable_after_ramp = self.params["autostart"]
        self.next_tick = -math.inf
        self.t_last = 0.0  # time of the last control step (node clock, or sensor stamp in lockstep)
        self.steps = 0
        self.infer_ms = 0.0
        self.hw_mode = ""  # the last hardware_mode heard ("": none yet)
        self.hold_pose: np.ndarray | None = None  # standby's targets
        self._unheard = False  # standby published nothing this step (lockstep: no tick used)

        sensor = qos_profile_sensor_data
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.pub_cmd = self.create_publisher(JointState, "joint_commands", reliable)
        self.pub_odom = self.create_publisher(Odometry, "odom/estimate", reliable)  # /odom: ground truth in sim
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", reliable)
        self.pub_obs = (self.create_publisher(Float32MultiArray, "~/observation",
                                              QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
                        if self.params["publish_observation"] else None)
        self.create_subscription(JointState, "joint_states", self._guard(self._on_joint_states), sensor)
        self.create_subscription(Imu, "imu/data", self._guard(self._on_imu), sensor)
        self.create_subscription(Twist, "cmd_vel", self._guard(self._on_cmd_vel), 10)
        self.create_subscription(String, commands.HARDWARE_MODE_TOPIC, self._guard(self._on_hw_mode),
                                 QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                            durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.create_service(SetBool, "~/enable", self._on_enable)
        if not self.params["lockstep"]:
            self.create_timer(self.dt, self._guard(self._on_timer))
        self.create_timer(DIAG_PERIOD_S, self._guard(self._diagnostics), clock=self.steady)
        self.create_timer(STEADY_WATCH_S, self._guard(self._steady_watch), clock=self.steady)

        self.msg_odom = Odometry()
        self.msg_odom.header.frame_id = "odom"
        self.msg_odom.child_frame_id = "base_link"
        PARAMETERS.attach(self, self._apply_parameters)
        self.get_logger().info(
            f"policy: bundle {b.path} (design {b.thigh:.2f}/{b.shin:.2f} m, task {b.task}), control "
            f"{1 / self.dt:g} Hz, {'lockstep' if self.params['lockstep'] else 'timer'}, "
            f"ramp {self.params['ramp_time']:g} s, "
            f"autostart {self.params['autostart']}")

    # -- parameters -----------------------------------------------------------------------
    def _read_parameters(self) -> dict:
        """The table's values (node_parameters): a bad value is one line naming it, exit 2."""
        params = PARAMETERS.declare_all(self)
        if not params["bundle"]:
            raise ParameterError("parameter 'bundle' is required: a design bundle directory "
                                 "(e.g. bundles/wow_orin_serl, written by `serl bundle`)")
        return params

    def _apply_parameters(self, changes: dict) -> str:
        """A run-time change of a dynamic parameter: the next control tick uses it."""
        self.params.update(changes)
        self.get_logger().info("parameters changed: " + ", ".join(f"{k}={v}" for k, v in changes.items()))
        return ""

    # -- inputs -----------------------------------------------------------------------------
    def _guard(self, fn):
        """Callbacks never raise: an unexpected error damps the robot and is logged."""
        def wrapped(*args):
            try:
                fn(*args)
            except Exception as e:  # noqa: BLE001 - the node must stay up on any input
                try:
                    what = f"{type(e).__name__}: {_show(str(e))[1:-1]}"
                    self.get_logger().error(f"{fn.__name__}: {what}")
                    self._damp(f"internal error in {fn.__name__}: {what}")
                except Exception:  # noqa: BLE001 - never let the safety path itself raise
                    self.mode = Mode.DAMPING
        return wrapped

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _steady_now(self) -> float:
        return self.steady.now().nanoseconds * 1e-9

    def _log_fault(self, text: str) -> None:
        """Every fault goes to the log, not only to /diagnostics: a new one at once, the same
        one again every LOG_EVERY_S (steady clock, so a stopped /clock cannot silence it)."""
        self.fault_log(text, self._steady_now())

    def _watch_clock_jumps(self) -> None:
        """Time going back (two /clock publishers in one domain, a bag looping) is logged:
        sensor ages are judged on this clock."""
        self.clock_jumps_back = 0
        self.clock_jump_last_s = 0.0
        self._jump_handle = self.get_clock().create_jump_callback(
            JumpThreshold(min_forward=None, min_backward=Duration(nanoseconds=-1), on_clock_change=False),
            post_callback=self._on_clock_jump)

    def _on_clock_jump(self, jump: TimeJump) -> None:
        """One log line per LOG_EVERY_S (the text is the same at every jump), the count in
        /diagnostics."""
        self.clock_jumps_back += 1
        self.clock_jump_last_s = jump.delta.nanoseconds * 1e-9
        self._log_fault(CLOCK_BACK)

    def _refuse_input(self, text: str) -> None:
        self.input_fault = text
        self._log_fault(text)

    def _on_joint_states(self, msg: JointState) -> None:
        try:
            q, qd = obs_lib.joint_arrays(self.names, list(msg.name), msg.position, msg.velocity)
        except (KeyError, ValueError) as e:
            self._refuse_input(f"bad /joint_states: {str(e.args[0] if e.args else e)[:160]}")  # names capped
            return
        if not (np.isfinite(q).all() and np.isfinite(qd).all()):
            self._refuse_input("NaN/inf in /joint_states")
            return
        self.js, self.rx_js, self.rx_js_steady = msg, self._now(), self._steady_now()
        self._maybe_lockstep()

    def _imu_refusal(self, msg: Imu) -> str:
        """Why an IMU sample is not a measurement ("" when it is): non-finite, not a unit
        quaternion, or beyond the IMU's full scale (the robot table)."""
        o, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
        if not _finite(o.w, o.x, o.y, o.z, w.x, w.y, w.z, a.x, a.y, a.z):
            return "NaN/inf in /imu/data"
        norm = math.sqrt(o.w * o.w + o.x * o.x + o.y * o.y + o.z * o.z)
        if abs(norm - 1.0) > 0.05:
            return f"/imu/data orientation is not a unit quaternion (norm {norm:.3f})"
        if max(abs(w.x), abs(w.y), abs(w.z)) > self.gyro_range:
            return f"/imu/data angular_velocity beyond the IMU's full scale ±{self.gyro_range:g} rad/s"
        if max(abs(a.x), abs(a.y), abs(a.z)) > self.accel_range:
            return f"/imu/data linear_acceleration beyond the IMU's full scale ±{self.accel_range:g} m/s²"
        return ""

    def _on_imu(self, msg: Imu) -> None:
        why = self._imu_refusal(msg)
        if why:
            self._refuse_input(why)
            return
        o, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
        quat = np.array([o.w, o.x, o.y, o.z])
        self.imu, self.rx_imu, self.rx_imu_steady = msg, self._now(), self._steady_now()
        note = self.filter.predict(_stamp_s(msg.header.stamp), quat, np.array([w.x, w.y, w.z]),
                                   np.array([a.x, a.y, a.z]))
        if note:
            self._log_fault(note)
        if "refused" not in note:
            self._publish_odom(msg, quat)
        self._maybe_lockstep()

    def _on_cmd_vel(self, msg: Twist) -> None:
        c = np.array([msg.linear.x, msg.linear.y, msg.angular.z])
        if not np.isfinite(c).all():
            self.input_fault = "NaN/inf in /cmd_vel"
            return
        if self.params["clamp_cmd_vel"]:
            for i, k in enumerate(("vx", "vy", "yaw_rate")):
                if k in self.bundle.commands:
                    c[i] = np.clip(c[i], *self.bundle.commands[k])
        self.command, self.rx_cmd = c, self._now()
        if self.cmd_timed_out:
            self.cmd_timed_out = False
            self.get_logger().info("/cmd_vel again: following it")

    def _cmd_vel_watch(self) -> None:
        """Past `cmd_vel_timeout` of silence the command is zero velocity, with one warning
        (ros2_control's diff_drive_controller, twist_mux): a dead teleop stops the robot."""
        age = self._now() - self.rx_cmd
        if self.cmd_timed_out or self.rx_cmd == -math.inf or age <= self.params["cmd_vel_timeout"]:
            return
        self.cmd_timed_out = True
        self.command = np.zeros(3)
        self.get_logger().warn(f"no /cmd_vel for {age:.3f} s (cmd_vel_timeout "
                               f"{self.params['cmd_vel_timeout']:g} s): commanding zero velocity")

    def _on_hw_mode(self, msg: String) -> None:
        self.hw_mode = msg.data

    def _on_enable(self, req: SetBool.Request, res: SetBool.Response) -> SetBool.Response:
        if not req.data:
            self._damp("disabled via ~/enable")
            res.success, res.message = True, "disabled: damping"
            return res
        if self.mode == Mode.POLICY:
            res.success, res.message = True, "already running the policy"
        elif self.mode == Mode.HOLDING:
            self._start_policy(self.t_last)
            res.success, res.message = True, "policy enabled"
        elif self.mode == Mode.STANDBY:
            self.enable_after_ramp = True
            res.success, res.message = True, "the policy starts once the hardware is active"
        else:
            self.input_fault = ""
            fault = self._fault(self._now()) or self._pose_fault()
            if fault or self.js is None:
                res.success, res.message = False, f"cannot enable: {fault or 'no sensor data yet'}"
                return res
            self.enable_after_ramp = True
            self._set_mode(Mode.STANDBY, "")
            res.success = True
            res.message = (f"once the hardware is active: ramping to the default pose over "
                           f"{self.params['ramp_time']:g} s, then policy")
        self._diagnostics()
        return res

    # -- control ----------------------------------------------------------------------------
    def _maybe_lockstep(self) -> None:
        """Lockstep: step once both sensors carry the same stamp at or past the next tick."""
        if not self.params["lockstep"] or self.js is None or self.imu is None:
            return
        ts, ti = _stamp_s(self.js.header.stamp), _stamp_s(self.imu.header.stamp)
        if abs(ts - ti) > 1e-6 or ts < self.next_tick - 1e-6:
            return
        tick, self.next_tick = self.next_tick, ts + self.dt
        self._step(ts)
        if self._unheard:  # nothing sent, so the sim waits: the next sample is this tick's
            self.next_tick = tick

    def _on_timer(self) -> None:
        self._step(self._now())

    def _fault(self, now: float) -> str:
        if self.input_fault:
            return self.input_fault
        timeout = self.params["sensor_timeout"]
        for topic, rx in (("/joint_states", self.rx_js), ("/imu/data", self.rx_imu)):
            if rx == -math.inf:
                return f"no {topic} yet"
            if now - rx > timeout + 1e-9:
                return f"stale {topic}: nothing for {now - rx:.3f} s (sensor_timeout {timeout:g} s)"
        stale = self._steady_stale()
        if stale:
            return stale
        assert self.imu is not None  # heard: rx_imu is set with it
        o = self.imu.orientation
        gz = obs_lib.gravity_from_quat(np.array([[o.w, o.x, o.y, o.z]]))[0, 2]
        tilt = math.acos(float(np.clip(-gz, -1.0, 1.0)))
        if tilt > self.params["max_tilt"]:
            return f"tilt {tilt:.2f} rad beyond max_tilt {self.params['max_tilt']:g} rad"
        return ""

    def _steady_stale(self) -> str:
        """Sensor silence on the steady clock (`SteadySensorWatch`): under use_sim_time a
        dead sim stops /clock, so the node-clock check above never fires; this one does."""
        hint = " (has /clock stopped?)" if self.get_parameter("use_sim_time").value else ""
        return self.steady_watch.check(self._steady_now(), {"/joint_states": self.rx_js_steady,
                                                            "/imu/data": self.rx_imu_steady}, hint)

    def _steady_watch(self) -> None:
        """The steady-clock half of the stale-sensor check, on its own steady timer."""
        if self.mode in (Mode.RAMPING, Mode.HOLDING, Mode.POLICY):
            stale = self._steady_stale()
            if stale:
                self._damp(stale)
                self._publish_damping()

    def _pose_fault(self) -> str:
        """The measured pose beyond the joint limits by more than the hardware's margin (the
        robot table): no ramp starts from there."""
        if self.js is None:
            return ""
        q, _ = obs_lib.joint_arrays(self.names, list(self.js.name), self.js.position, self.js.velocity)
        bad = [(n, x, lo, hi) for n, x, lo, hi in zip(self.names, q, self.lower, self.upper, strict=True)
               if not lo - self.margin <= x <= hi + self.margin]
        if not bad:
            return ""
        n, x, lo, hi = bad[0]
        return (f"measured pose beyond the joint limits: {n} = {_show(float(x))} rad outside [{lo:g}, {hi:g}] "
                f"+ margin {self.margin:g} rad ({len(bad)} joint{'s' if len(bad) > 1 else ''})")

    def _step(self, now: float) -> None:
        self.t_last = now
        self._cmd_vel_watch()
        if self.mode == Mode.DAMPING:
            self._publish_damping()
            return
        fault = self._fault(now)
        if self.mode == Mode.WAITING:
            fault = fault or self._pose_fault()
            if fault:
                self.reason = fault
                self._log_fault(fault)
                if self.input_fault:  # a bad message before the start: wait for good ones
                    self.input_fault = ""
                return
            self._set_mode(Mode.STANDBY, "")
        elif fault:
            self._damp(fault)
            self._publish_damping()
            return
        if not self._follow_hardware(now):
            return
        if self.mode == Mode.RAMPING:
            T = self.params["ramp_time"]
            alpha = 1.0 if T <= 0 else min(1.0, (now - self.ramp_t0) / T)
            if alpha < 1.0:
                self._publish_targets(self.ramp_from + alpha * (self.bundle.default_pose - self.ramp_from))
                return
            if self.enable_after_ramp:
                self._start_policy(now)
            else:
                self._set_mode(Mode.HOLDING, "")
        if self.mode == Mode.HOLDING:
            self._publish_targets(self.bundle.default_pose)
            return
        self._policy_step(now)

    def _follow_hardware(self, now: float) -> bool:
        """The activation contract: True to go on with the ramp or the policy; else standby
        published hold targets (or nothing, before any hardware_mode was heard)."""
        self._unheard = False
        active = self.hw_mode == commands.ACTIVE
        if self.mode != Mode.STANDBY and not active:
            self._set_mode(Mode.STANDBY, f"hardware {self.hw_mode}: stopped")
        if self.mode != Mode.STANDBY:
            return True
        if active:
            self._start_ramp(now)
            return True
        self.reason = f"{commands.HARDWARE_MODE_TOPIC}: {self.hw_mode or 'none heard yet'}"
        if not self.hw_mode:
            self._unheard = True
            return False
        assert self.js is not None  # the policy steps only once the joints are heard (_fault)
        q, _ = obs_lib.joint_arrays(self.names, list(self.js.name), self.js.position, self.js.velocity)
        if self.hw_mode != commands.RAMPING or self.hold_pose is None:
            self.hold_pose = q  # frozen while the hardware ramps its gains toward it
        self._publish_targets(self.hold_pose)
        return False

    def _policy_step(self, now: float) -> None:
        phase = ((now - self.t_enable) / self.cfg.gait_period_s) % 1.0
        b = self.bundle
        o = obs_lib.from_messages(self.cfg, self.names, self.js, self.imu, self.command, b.default_pose,
                                  self.last_action, phase)
        w0 = time.perf_counter()
        with torch.no_grad():
            y = self.student(torch.from_numpy(o[None])).numpy()[0].astype(np.float64)
        self.infer_ms = 1e3 * (time.perf_counter() - w0)
        if not np.isfinite(y).all():
            self._damp("NaN/inf in the student's output")
            self._publish_damping()
            return
        action = np.clip(y[:ACTION_DIM], -b.action_clip, b.action_clip)
        self._publish_targets(b.targets(action))
        self.last_action = action
        note = self.filter.update(y[ACTION_DIM:])
        if note:
            self._log_fault(note)
        self.steps += 1
        if self.pub_obs is not None:
            self.pub_obs.publish(Float32MultiArray(data=o.tolist()))

    def _publish_damping(self) -> None:
        m = damping_request(self.names)
        m.header.stamp = self.get_clock().now().to_msg()  # when the node decided to damp
        self.pub_cmd.publish(m)

    def _publish_targets(self, q: np.ndarray) -> None:
        m = JointState()
        m.header.stamp = self.get_clock().now().to_msg()
        m.name = self.names
        m.position = [float(x) for x in q]
        m.velocity = [0.0] * len(q)
        m.effort = [0.0] * len(q)
        self.pub_cmd.publish(m)

    # -- mode changes -----------------------------------------------------------------------
    def _set_mode(self, mode: Mode, reason: str) -> None:
        changed = mode != self.mode or reason != self.reason
        if mode == Mode.STANDBY and self.mode != Mode.STANDBY:
            self.hold_pose = None  # standby holds the pose measured from now on
        self.mode, self.reason = mode, reason
        if changed:
            text = f"{mode.value}{': ' + reason if reason else ''}"
            if mode == Mode.DAMPING:
                self.get_logger().warn(text)
            else:
                self.get_logger().info(text)
            self._diagnostics()

    def _start_ramp(self, now: float) -> None:
        assert self.js is not None  # the ramp starts only once the joints are heard (_fault)
        q, _ = obs_lib.joint_arrays(self.names, list(self.js.name), self.js.position, self.js.velocity)
        self.ramp_from, self.ramp_t0 = q, now
        self._set_mode(Mode.RAMPING, "")

    def _start_policy(self, now: float) -> None:
        self.student.reset()
        self.last_action = np.zeros(ACTION_DIM)
        self.t_enable = now
        self._set_mode(Mode.POLICY, "")

    def _damp(self, reason: str) -> None:
        if self.mode != Mode.DAMPING:
            self._set_mode(Mode.DAMPING, reason)

    # -- outputs ----------------------------------------------------------------------------
    def _publish_odom(self, imu: Imu, quat: np.ndarray) -> None:
        od = self.msg_odom
        od.header.stamp = imu.header.stamp
        p, q = od.pose.pose.position, od.pose.pose.orientation
        p.x, p.y, p.z = self.filter.position.tolist()
        q.w, q.x, q.y, q.z = quat.tolist()
        v = self.filter.velocity
        lv = od.twist.twist.linear
        lv.x, lv.y, lv.z = v.tolist()
        w = imu.angular_velocity
        an = od.twist.twist.angular
        an.x, an.y, an.z = w.x, w.y, w.z
        cov = np.zeros((6, 6))
        cov[:3, :3] = self.filter.covariance  # the Kalman filter's P of the body velocity
        od.twist.covariance = cov.ravel().tolist()
        od.pose.covariance[0] = -1.0  # position is dead reckoning of that velocity: not estimated
        self.pub_odom.publish(od)

    def _diagnostics(self) -> None:
        st = DiagnosticStatus(name="wow_orin_policy: policy", hardware_id="policy_node")
        st.level = {Mode.DAMPING: DiagnosticStatus.ERROR, Mode.WAITING: DiagnosticStatus.WARN}.get(
            self.mode, DiagnosticStatus.OK)
        st.message = f"{self.mode.value}: {self.reason}" if self.reason else self.mode.value
        values = {"mode": self.mode.name.lower(), "reason": self.reason, "policy_steps": str(self.steps),
                  "inference_ms": f"{self.infer_ms:.3f}", "bundle": str(self.bundle.path),
                  "max_tilt": f"{self.params['max_tilt']:g}",
                  "cmd_vel_timeout": f"{self.params['cmd_vel_timeout']:g}",
                  "clock_jumps_back": str(self.clock_jumps_back),
                  "clock_jump_last_s": f"{self.clock_jump_last_s:.6f}"}
        st.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(arr)


def main(args: list[str] | None = None) -> int:
    torch.set_num_threads(1)  # batch-1 inference: threads only add latency and memory
    return run_node("policy_node", PolicyNode, args, usage=USAGE, errors=(BundleError, ParameterError))


if __name__ == "__main__":
    sys.exit(main())
