"""The HIL plant: one MuJoCo Wow Orin behind emulated A1 motors and an emulated VN-100.

The robot is the sim's engine (`BatchedEngine`, N = 1) for the bundle's design, with one
physics step per hardware period. Each emulated motor (the A1 emulator of wow_orin_hw,
its rotor model replaced by `PlantMotor`) reads its rotor position and velocity from its
joint through the plant's own wiring table, and every packet it receives sets its
firmware PD law, which the plant turns into the joint-side law the engine applies on every
physics step (`law_at_joint`). The emulated IMU (wow_orin_hw's VN-100 emulator) is fed the
IMU site's motion with noise and bias.

Pacing: the plant steps when every listening motor has received a command since the last
step (one completed bus cycle), by the wall time between that cycle's end and the last
one's, but at most one hardware period: a slow machine slows the plant's clock instead of
breaking the loop, and hw_node's catch-up cycles after a late one see the motion real
motors would show (its position-step detector compares steps with steady-clock time). A
`gate` (the HIL's: at each policy tick, until that tick's command reached the motors, and
while the newest IMU sample is old) holds the clock, for at most GATE_MAX_S of wall time:
a starved process pauses plant time instead of acting late in it. After a hold the next
step waits for a whole fresh bus cycle. The emulators answer at once from the latest plant
state; they never wait for a step.

Holding: at power-up the robot is in the jig (`stage` "jig": the whole state is put back at
`hold_pose` after every step, so time advances and the motors read that pose); `gantry()`
keeps only the pelvis held where it stands in the default pose (the legs move under the
motors, the feet just touch the floor), and `release()` lets it stand on its own.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from wow_orin_description.robot import RobotSpec
from wow_orin_hil.plant_table import PlantTable, WiredMotor
from wow_orin_hw.a1_protocol import MODE_FOC, MotorCommand
from wow_orin_hw.emulator import EmulatedMotor, Emulator
from wow_orin_hw.units import KD_FACTOR, KP_FACTOR
from wow_orin_hw.vn100_emulator import Noise, PhysicalState, Vn100Emulator
from wow_orin_sim.config import EngineConfig
from wow_orin_sim.engine import BatchedEngine, Readouts, quat_to_mat
from wow_orin_sim.node_parameters import PARAMETERS as SIM_PARAMETERS

TWO_PI = 2.0 * math.pi
# VN-100 class noise on the emulated IMU (per sample) and a fixed bias per run.
IMU_NOISE = {"gyro_std": 0.003, "accel_std": 0.03, "attitude_std": 0.003}
IMU_BIAS_GYRO = 0.002  # rad/s, per axis at most
IMU_BIAS_ACCEL = 0.03  # m/s², per axis at most
LATENCY_JOINT = "left_hip_pitch"  # whose packets time the commands (it moves every step)
LATENCY_TOL_RAD = 0.02  # rotor rad: a packet carries a command whose target it is within this
ON_TIME_FACTOR = 1.5  # a bus cycle completed within 1.5 periods of the last is on time
GATE_POLL_S = 0.0005
MIN_STEP_S = 0.0005
GATE_MAX_S = 0.75  # the longest the gate holds the clock (a commander that died: time goes on),
# inside the HIL's hw watchdog (1.0 s) and longer than the 0.51 s starvations seen at load 9-14


def law_at_joint(cmd: MotorCommand | None, m: WiredMotor, gear: float, encoder_turns: int,
                 peak_torque: float) -> tuple[float, float, float, float]:
    """The A1 firmware law of one packet, tau_r = T + 26.07·K_P·(Pos − enc) + K_W/100·(W −
    dq_r) clamped to ±peak/gear, written at the joint through the true wiring:
    (kp, kd, tau_ff, tau_limit) with tau_joint = tau_ff − kp·q − kd·qd."""
    c = m.direction * m.ratio * gear
    limit = m.ratio * peak_torque
    if cmd is None or cmd.mode != MODE_FOC:
        return 0.0, 0.0, 0.0, limit
    a, b = KP_FACTOR * cmd.kp, cmd.kd / KD_FACTOR
    pos = cmd.q - TWO_PI * encoder_turns - gear * m.mount_offset_rad
    return c * c * a, c * c * b, c * (cmd.tau + a * pos + b * cmd.dq), limit


class PlantMotor(EmulatedMotor):
    """An emulated A1 whose rotor is a joint of the plant: no rotor model of its own. A
    step's motion is spread over its own length of wall time after the step (`motion`):
    a reading soon after a step sees only the motion that time allows, as a real motor's
    would (hw_node's position-step detector compares readings with steady-clock time, and
    a 5 ms step read 1.1 ms after the last reading tripped it)."""

    plant: Plant | None = None
    motion: tuple[float, float, float, float] | None = None  # rotor from, to, wall s at the step, span s

    def advance(self, now: float) -> None:
        m = self.motion
        if m is None:
            return
        q0, q1, t0, span = m
        f = 1.0 if span <= 0.0 else min(1.0, max(0.0, (now - t0) / span))
        self.q_r = q0 + f * (q1 - q0)

    def moved(self, q_r: float, dq_r: float, span: float, now: float | None = None) -> None:
        """The plant stepped `span` s: the rotor goes from where it reads now to `q_r`, over
        `span` plus what the last step's motion had left. Folding an unfinished motion
        into the new span instead would show two steps' motion in one step's wall time,
        twice the joint's speed, which hw_node rightly reads as a position step."""
        now = time.monotonic() if now is None else now
        if self.motion is None:
            self.motion = (q_r, q_r, now, 0.0)
        else:
            _, _, t0, last_span = self.motion
            left = max(0.0, t0 + last_span - now)
            self.advance(now)
            self.motion = (self.q_r, q_r, now, span + left)
        self.dq_r = dq_r

    def handle(self, cmd: MotorCommand, now: float) -> bytes | None:
        reply = super().handle(cmd, now)
        if self.plant is not None and not self.faults.disconnected:
            self.plant.received(self, cmd, now)
        return reply


@dataclass
class CycleStats:
    """Wall time of each completed bus cycle and of each plant step."""

    starts: deque = field(default_factory=lambda: deque(maxlen=200_000))
    sim: deque = field(default_factory=lambda: deque(maxlen=200_000))  # plant time after each
    step_s: deque = field(default_factory=lambda: deque(maxlen=200_000))
    holds_s: deque = field(default_factory=lambda: deque(maxlen=200_000))  # wall s of each gate hold
    gate_fail_opens: int = 0  # holds that ran out GATE_MAX_S: plant time went on without the commander

    def sim_at(self, wall: float) -> float:
        """Plant time at steady-clock time `wall` (after the last step begun by then)."""
        starts = np.asarray(self.starts)[:len(self.sim)]
        i = int(np.searchsorted(starts, wall, side="right")) - 1
        return float(self.sim[i]) if i >= 0 else 0.0

    def on_time_fraction(self, period: float) -> float:
        t = np.asarray(self.starts)
        if len(t) < 2:
            return math.nan
        return float(np.mean(np.diff(t) <= ON_TIME_FACTOR * period))


class Plant:
    """The simulated robot, its emulated motors (ptys) and IMU (pty), and the pacing thread."""

    def __init__(self, spec: RobotSpec, table: PlantTable, design: tuple[float, float],
                 hold_pose: Sequence[float], rate_hz: float = 200.0, seed: int = 0,
                 imu_rate_hz: float = 200.0) -> None:
        self.spec = spec
        self.table = table
        self.period = 1.0 / rate_hz
        assert spec.a1 is not None, "a robot driven by A1 motors"
        self.gear = spec.a1.gear_ratio
        self.peak = spec.a1.peak_torque_nm
        cfg = EngineConfig(physics_dt=spec.timing.physics_dt_s, control_dt=self.period, n_threads=1)
        self.engine = BatchedEngine(np.array([design], dtype=np.float64), cfg, seed=seed)
        self.index = {name: i for i, name in enumerate(spec.joint_names)}
        self.entries = [table.motor_for(j) for j in spec.joint_names]  # joint-table order
        self.motors: dict[str, PlantMotor] = {}
        for e in self.entries:
            pm = PlantMotor(e.motor_id, self.gear, spec.a1.rotor_inertia_kgm2, self.peak,
                            powerup_turns=int(e.powerup_turns or 0))
            pm.plant = self
            self.motors[e.key] = pm
        self._slot = {id(pm): self.index[e.joint] for e, pm in
                      ((e, self.motors[e.key]) for e in self.entries)}
        self.commands: list[MotorCommand | None] = [None] * spec.num_joints
        self._seen = [False] * spec.num_joints
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self.stage = "jig"
        self.hold_qpos = self.standing_qpos(hold_pose)
        self.engine.reset([0])
        self.gantry_qpos = self.engine.get_state()[0, 1:8].copy()  # the home keyframe's pelvis
        self.engine.reset([0], qpos=self.hold_qpos[None])
        self.cycles = 0
        self._sim_time = float(self.engine.read().time[0])
        self._last_step_wall: float | None = None
        self._gated_since = 0.0
        self._failed_open = False
        self._t_complete: float | None = None
        self.stats = CycleStats()
        self.latency_joint = self.index[LATENCY_JOINT]
        self.packet_log: deque = deque(maxlen=200_000)  # (steady s, rotor target) of that joint
        self._latency_q = math.nan  # its newest packet's rotor target
        self.on_step: list[Callable[[Readouts], None]] = []
        self.gate: Callable[[float], bool] | None = None  # False: hold the clock (see below)
        rng = np.random.default_rng([seed, 7])
        noise = Noise(**IMU_NOISE, seed=seed,
                      gyro_bias=tuple(rng.uniform(-IMU_BIAS_GYRO, IMU_BIAS_GYRO, 3)),
                      accel_bias=tuple(rng.uniform(-IMU_BIAS_ACCEL, IMU_BIAS_ACCEL, 3)))
        self.imu = Vn100Emulator(rate_hz=imu_rate_hz, noise=noise)
        self.emulator = Emulator(table.emulator_bus_map(), motors=self.motors)
        self._publish_state(self.engine.read())
        self._thread = threading.Thread(target=self._run, daemon=True, name="hil-plant")

    # --- geometry ------------------------------------------------------------------------
    def standing_qpos(self, pose: Sequence[float]) -> np.ndarray:
        """The home keyframe with the actuated joints at `pose`, the pelvis raised or lowered
        so the lower sole is where the standing pose has it (the gantry's height)."""
        e, m = self.engine, self.engine.models[0]
        e.reset([0])
        nq = m.nq
        home = e.get_state()[0, 1:1 + nq].copy()
        floor = float(e.read().foot_pos[0, :, 2].min())
        q = home.copy()
        for name, v in zip(self.spec.joint_names, pose, strict=True):
            q[m.jnt_qposadr[m.joint(name).id]] = v
        e.reset([0], qpos=q[None])
        q[2] += floor - float(e.read().foot_pos[0, :, 2].min())
        return q

    # --- the emulators' side -------------------------------------------------------------
    def received(self, motor: PlantMotor, cmd: MotorCommand, now: float) -> None:
        """A packet reached `motor` (its bus thread): its law from the next step on."""
        j = self._slot[id(motor)]
        if j == self.latency_joint:
            self.packet_log.append((now, cmd.q))
            self._latency_q = cmd.q
        with self._cond:
            self.commands[j] = cmd
            self._seen[j] = True
            if self._t_complete is None and self._cycle_complete():
                self._t_complete = now  # the bus cycle's end, by the packet that ended it
                self._cond.notify()

    def _cycle_complete(self) -> bool:
        return all(seen or self.motors[e.key].faults.disconnected
                   for seen, e in zip(self._seen, self.entries, strict=True))

    # --- stepping ------------------------------------------------------------------------
    def start(self) -> Plant:
        self.emulator.start()
        self.imu.start()
        self._thread.start()
        return self

    @property
    def held(self) -> bool:
        return self.stage != "free"

    def gantry(self) -> None:
        """Out of the jig, the pelvis still held: the motors move the legs."""
        self.stage = "gantry"

    def release(self) -> None:
        """Out of the gantry: from the next step the robot stands on its own."""
        self.stage = "free"

    def _held_by_gate(self) -> bool:
        """True while the gate holds the clock (for at most GATE_MAX_S of wall time, then
        open until the gate passes again: a commander that died does not stop time). When a
        hold ends, the bus cycle in progress is dropped: the next step runs under packets
        sent after the commander's answer, so that answer acts from the plant time it was
        computed at."""
        if self.gate is None or self.gate(self._sim_time):
            self._failed_open = False
            if self._gated_since:
                self.stats.holds_s.append(time.monotonic() - self._gated_since)
                self._gated_since = 0.0
                with self._cond:
                    self._seen = [False] * len(self._seen)
                    self._t_complete = None
            return False
        if self._failed_open:  # open until the commander is heard again
            return False
        now = time.monotonic()
        self._gated_since = self._gated_since or now
        if now - self._gated_since < GATE_MAX_S:
            self._stop.wait(GATE_POLL_S)  # the commander is behind: time waits for it
            self._last_step_wall = None  # the pause is no time for the robot
            return True
        self.stats.gate_fail_opens += 1
        self._gated_since, self._failed_open = 0.0, True
        return False

    def _run(self) -> None:
        while not self._stop.is_set():
            if self._held_by_gate():
                continue
            with self._cond:
                if not self._cycle_complete():
                    self._cond.wait(0.05)
                if not self._cycle_complete():
                    continue
                self._seen = [False] * len(self._seen)
                commands = list(self.commands)
                now = self._t_complete or time.monotonic()
                self._t_complete = None
                self.stats.starts.append(now)
            # As long as the wall time between this bus cycle's end and the last one's (at
            # most a period): what the driver sees between two readings is real motion.
            last = self._last_step_wall
            self._last_step_wall = now
            dt = self.period if last is None else min(self.period, max(MIN_STEP_S, now - last))
            self.step(commands, dt)
            self.stats.sim.append(self._sim_time)

    @property
    def sim_time(self) -> float:
        return self._sim_time

    def step(self, commands: Sequence[MotorCommand | None], dt: float | None = None) -> Readouts:
        """`dt` (default one hardware period) under the laws of `commands` (joint order)."""
        w0 = time.perf_counter()
        laws = np.array([law_at_joint(c, e, self.gear, int(e.powerup_turns or 0), self.peak)
                         for c, e in zip(commands, self.entries, strict=True)])
        zero = np.zeros(len(laws))
        e = self.engine
        e.set_motor_law(0, laws[:, 0], laws[:, 1], zero, zero, laws[:, 2], laws[:, 3])
        e.models[0].opt.timestep = self.period if dt is None else dt
        r = e.step(np.zeros((1, e.nu)))
        if self.stage == "jig":
            e.reset([0], qpos=self.hold_qpos[None])
            r = e.read()
        elif self.stage == "gantry":
            state = e.get_state()[0]
            nq = e.models[0].nq
            q, v = state[1:1 + nq].copy(), state[1 + nq:].copy()
            q[:7], v[:6] = self.gantry_qpos, 0.0
            e.reset([0], qpos=q[None], qvel=v[None, :len(v)])
            r = e.read()
        elif not (np.isfinite(r.base_pos).all() and np.isfinite(r.joint_pos).all()):
            e.reset([0], qpos=self.hold_qpos[None])  # never happens at these gains; never NaN out
            r = e.read()
        self.cycles += 1
        self._publish_state(r, float(r.time[0]) - self._sim_time)
        self._sim_time = float(r.time[0])
        self.stats.step_s.append(time.perf_counter() - w0)
        for cb in self.on_step:
            cb(r)
        return r

    def push(self) -> None:
        """sim_node's ~/push with its default force and duration, on the pelvis from the next
        step (call it from the plant's thread: an `on_step` callback)."""
        self.engine.apply_force([0], np.array(SIM_PARAMETERS["push_force"].default),
                                SIM_PARAMETERS["push_duration"].default)

    def carries(self, q: float) -> bool:
        """The latency joint's newest packet carries joint target `q` (read back through
        the true table)."""
        return abs(self._latency_q - self.rotor_target(self.latency_joint, q)) < LATENCY_TOL_RAD

    def rotor_target(self, joint: int, q: float) -> float:
        """The encoder angle at which joint `joint` is at `q` (true table, this power-up)."""
        e = self.entries[joint]
        return (self.gear * (e.direction * e.ratio * q + e.mount_offset_rad)
                + TWO_PI * int(e.powerup_turns or 0))

    def _publish_state(self, r: Readouts, span: float = 0.0) -> None:
        """Each motor's rotor from its joint (true table), spread over the step's `span`
        (`PlantMotor.moved`), the IMU's physical state."""
        g = self.gear
        for e, q, qd in zip(self.entries, r.joint_pos[0], r.joint_vel[0], strict=True):
            self.motors[e.key].moved(g * (e.direction * e.ratio * float(q) + e.mount_offset_rad),
                                     g * e.direction * e.ratio * float(qd), span)
        rot = quat_to_mat(r.imu_quat)[0]
        self.imu.state = PhysicalState(
            orientation_wxyz=tuple(float(x) for x in r.imu_quat[0]),
            angular_velocity_world=tuple(float(x) for x in rot @ r.base_ang_vel_body[0]),
            specific_force_world=tuple(float(x) for x in rot @ r.imu_acc[0]))

    def stop(self) -> None:
        self._stop.set()
        with self._cond:
            self._cond.notify()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        self.emulator.stop()
        self.imu.stop()
        self.engine.close()
