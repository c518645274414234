"""The batched MuJoCo engine: N robots, each with its own design, one native call per step.

Every robot owns an MjModel (its design plus its domain randomisation); one control period
(K physics substeps, PD inside the physics via position actuators) of all robots is a
single `mujoco.rollout` call across a persistent thread pool, so no Python runs per
substep. Readouts are vectorised numpy over the returned states and sensors.
The ROS simulation node runs the same engine with N = 1. Any robot of
`wow_orin_description.registry` runs in it (`robot=`); Wow Orin is the default.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

import mujoco
import numpy as np
from mujoco import rollout

from wow_orin_description import load_robot
from wow_orin_description.mjcf import ModelOptions
from wow_orin_description.mjcf_parts import Coupling
from wow_orin_description.registry import build_model, scales
from wow_orin_description.robot import RobotSpec
from wow_orin_sim.config import EngineConfig

STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS
CONTROL_SPEC = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_XFRC_APPLIED
RobotIds = np.ndarray | Sequence[int]  # robot indices, an array or a list (np.asarray takes both)


@dataclass(frozen=True)
class Readouts:
    """Per-robot physical quantities after a step; arrays have leading dimension N."""

    time: np.ndarray  # (N,) s
    base_pos: np.ndarray  # (N, 3) world
    base_quat: np.ndarray  # (N, 4) w x y z, world
    base_lin_vel_world: np.ndarray  # (N, 3)
    base_lin_vel_body: np.ndarray  # (N, 3)
    base_ang_vel_body: np.ndarray  # (N, 3) = gyro (IMU axes are the pelvis axes)
    base_ang_vel_world: np.ndarray  # (N, 3)
    projected_gravity: np.ndarray  # (N, 3) unit gravity in the body frame
    imu_acc: np.ndarray  # (N, 3) accelerometer, m/s² (specific force)
    imu_quat: np.ndarray  # (N, 4) w x y z
    joint_pos: np.ndarray  # (N, nu) actuated joints, table order (Wow Orin: 9)
    joint_vel: np.ndarray  # (N, nu)
    joint_torque: np.ndarray  # (N, nu) actuator torque at the joint
    joint_power: np.ndarray  # (N, nu) mechanical power tau·qd, W
    foot_pos: np.ndarray  # (N, 2, 3) sole sites, world (left, right)
    foot_vel: np.ndarray  # (N, 2, 3)
    foot_force: np.ndarray  # (N, 2) normal contact force, N


def _quat_map() -> tuple[np.ndarray, np.ndarray]:
    """R = c + (q q^T).ravel() @ A: every rotation-matrix entry is a constant plus a linear
    combination of products q_i q_j, so the batch conversion is one outer product and one
    matrix product instead of dozens of small numpy ops (it dominated N = 1 readouts)."""
    a = np.zeros((4, 4, 9))
    c = np.array([1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0])
    w, x, y, z = range(4)
    terms = {  # entry: [(coef, i, j)] with R = c + sum coef * q_i q_j
        0: [(-2, y, y), (-2, z, z)], 1: [(2, x, y), (-2, w, z)], 2: [(2, x, z), (2, w, y)],
        3: [(2, x, y), (2, w, z)], 4: [(-2, x, x), (-2, z, z)], 5: [(2, y, z), (-2, w, x)],
        6: [(2, x, z), (-2, w, y)], 7: [(2, y, z), (2, w, x)], 8: [(-2, x, x), (-2, y, y)],
    }
    for k, ts in terms.items():
        for coef, i, j in ts:
            a[i, j, k] += coef
    return c, a.reshape(16, 9)


_QUAT_C, _QUAT_A = _quat_map()


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """(N, 4) w x y z -> (N, 3, 3) rotation matrices (body -> world)."""
    qq = (q[:, :, None] * q[:, None, :]).reshape(len(q), 16)
    return (qq @ _QUAT_A + _QUAT_C).reshape(len(q), 3, 3)


class BatchedEngine:
    """N robots with per-robot designs, stepped together: Wow Orin, or the fixed robot `robot`
    (its one design). Domain randomisation's added mass and COM offset are drawn in Wow
    Orin's units and applied scaled by the robot's mass and leg length (registry.scales; 1.0
    for Wow Orin), so every robot meets the same relative perturbations."""

    _dr_streams: dict[str, np.ndarray] | None  # the shared draws (RandomizationConfig.streams > 0)


    def __init__(self, designs: np.ndarray, config: EngineConfig | None = None, seed: int = 0,
                 robot: RobotSpec | None = None):
        self.cfg = config or EngineConfig()
        self.spec = robot or load_robot()
        sc = scales(self.spec)
        self._mass_scale, self._length_scale = sc.mass, sc.length
        designs = np.asarray(designs, dtype=np.float64).reshape(-1, 2)
        self.n = len(designs)
        self.nu = self.spec.num_joints
        self.decimation = self.cfg.decimation
        self.control_dt = self.cfg.control_dt
        self.joint_names = self.spec.joint_names
        unknown = (set(self.cfg.kp) | set(self.cfg.kd)) - set(self.joint_names)
        if unknown:
            raise ValueError(f"kp/kd overrides for unknown joints {sorted(unknown)}; "
                             f"known: {self.joint_names}")
        # ModelOptions checks the coupling's value; the config carries it as text (a node parameter).
        self._options = ModelOptions(timestep=self.cfg.physics_dt, coupling=cast(Coupling, self.cfg.coupling),
                                     kp=dict(self.cfg.kp), kd=dict(self.cfg.kd))
        self._base_models: dict[tuple[float, float], mujoco.MjModel] = {}
        self._emf_dof: tuple[np.ndarray, np.ndarray] | None = None  # see _motor_dofs
        self.seed(seed)
        n, nu = self.n, self.nu
        self.designs = np.full((n, 2), np.nan)
        self.default_pose = np.zeros((n, nu))
        self._home_qpos: np.ndarray | None = None
        self.models: list[mujoco.MjModel] = [None] * n
        # Domain-randomisation parameters (privileged information for the teacher).
        self.friction = np.ones(n)
        self.added_mass = np.zeros(n)
        self.com_offset = np.zeros((n, 3))
        self.motor_strength = np.ones((n, nu))
        self.kp_scale = np.ones((n, nu))
        self.damping_scale = np.ones(n)
        # Damped safe state per robot: actuator stiffness 0, damping kept (docs/physics.md#damping-mode).
        self.damping_mode = np.zeros(n, dtype=bool)
        self.set_designs(designs)

        m0 = self.models[0]
        self._layout(m0)
        nthread = self.cfg.n_threads or os.cpu_count() or 1
        self.n_threads = nthread
        self._datas = [mujoco.MjData(m0) for _ in range(nthread)]
        self._pool = rollout.Rollout(nthread=nthread)
        k = self.decimation
        self._state = np.zeros((n, self.nstate))
        self._ctrl = np.zeros((n, k, self.nctrl))
        self._state_out = np.zeros((n, k, self.nstate))
        self._sens_out = np.zeros((n, k, m0.nsensordata))
        self._sens = np.zeros((n, m0.nsensordata))
        self._warmstart = np.zeros((n, m0.nv))
        self._force = np.zeros((n, 3))  # external force on the pelvis, world frame
        self._force_steps = np.zeros(n, dtype=np.int64)
        self._xfrc_dirty = False  # some robot's xfrc control columns are non-zero
        self.push_active = np.zeros(n, dtype=bool)  # a push happened this control step
        self.last_push = np.zeros((n, 2))
        self._readouts: Readouts | None = None
        self.reset()

    # -- model management -------------------------------------------------------------
    def _layout(self, m: mujoco.MjModel) -> None:
        self.nstate = mujoco.mj_stateSize(m, STATE_SPEC)
        self.nctrl = mujoco.mj_stateSize(m, CONTROL_SPEC)
        if self.nstate != 1 + m.nq + m.nv + m.na:
            raise RuntimeError("unexpected MuJoCo state layout")
        self._base_body = m.body("base_link").id
        self._xfrc = slice(m.nu + 6 * self._base_body, m.nu + 6 * self._base_body + 3)
        self._qadr = np.array([m.jnt_qposadr[m.joint(j).id] for j in self.joint_names])
        self._vadr = np.array([m.jnt_dofadr[m.joint(j).id] for j in self.joint_names])
        self._qpos0 = 1
        self._qvel0 = 1 + m.nq
        self._floor = m.geom("floor").id

        def sens(name: str) -> slice:
            s = m.sensor(name)
            return slice(int(s.adr[0]), int(s.adr[0] + s.dim[0]))

        self._s_acc = sens("imu_acc")
        self._s_quat = sens("imu_quat")
        self._s_tau = np.r_[[sens(f"{j}_tau").start for j in self.joint_names]]
        feet = self.spec.sensors.foot_sites
        self._s_foot_pos = [sens(f"{f}_pos") for f in feet]
        self._s_foot_vel = [sens(f"{f}_vel") for f in feet]
        self._s_foot_force = [sens(f"{f}_force").start for f in feet]
        self._s_foot_pos_idx = np.r_[tuple(self._s_foot_pos)]
        self._s_foot_vel_idx = np.r_[tuple(self._s_foot_vel)]
        self._jpos_idx = self._qpos0 + self._qadr
        self._jvel_idx = self._qvel0 + self._vadr

    def _base_model(self, design: tuple[float, float]) -> mujoco.MjModel:
        key = (round(design[0], 6), round(design[1], 6))
        if key not in self._base_models:
            xml = build_model(self.spec, key[0], key[1], self._options)
            self._base_models[key] = mujoco.MjModel.from_xml_string(xml)
        return self._base_models[key]

    def set_designs(self, designs: np.ndarray, ids: np.ndarray | None = None) -> None:
        """Give robots `ids` new designs (rebuilding only the robots whose design changed).
        Call `reset(ids)` afterwards: a robot keeps its old state until then."""
        ids = np.arange(self.n) if ids is None else np.asarray(ids)
        designs = np.asarray(designs, dtype=np.float64).reshape(len(ids), 2)
        for i, d in zip(ids, designs, strict=True):
            if np.array_equal(self.designs[i], d):
                continue
            base = self._base_model((float(d[0]), float(d[1])))
            self.models[i] = copy.copy(base)
            self.designs[i] = d
            self.default_pose[i] = self.spec.default_pose(float(d[0]), float(d[1]))
            self._apply_randomization(i)
            if self._home_qpos is not None:
                self._home_qpos[i] = base.key("home").qpos
        if self._home_qpos is None:
            self._home_qpos = np.stack([self._base_model(tuple(d)).key("home").qpos
                                        for d in self.designs])

    def _apply_randomization(self, i: int) -> None:
        m, b = self.models[i], self._base_model(tuple(self.designs[i]))
        m.geom_friction[self._floor_id(b), 0] = b.geom_friction[self._floor_id(b), 0] * self.friction[i]
        base = b.body("base_link").id
        m.body_mass[base] = b.body_mass[base] + self.added_mass[i] * self._mass_scale
        m.body_inertia[base] = b.body_inertia[base] * (m.body_mass[base] / b.body_mass[base])
        m.body_ipos[base] = b.body_ipos[base] + self.com_offset[i] * self._length_scale
        s = self.kp_scale[i]
        m.actuator_gainprm[:, 0] = b.actuator_gainprm[:, 0] * s
        m.actuator_biasprm[:, 1] = b.actuator_biasprm[:, 1] * s
        m.actuator_biasprm[:, 2] = b.actuator_biasprm[:, 2] * s
        if self.damping_mode[i]:
            # force = kp*ctrl - kp*q - kd*qd  ->  -kd*qd: no stiffness, damping only.
            m.actuator_gainprm[:, 0] = 0.0
            m.actuator_biasprm[:, 1] = 0.0
        m.actuator_forcerange[:] = b.actuator_forcerange * self.motor_strength[i][:, None]
        # Joint damping = passive x damping scale + back-EMF x motor strength: a stronger
        # motor's envelope still reaches zero torque at the joint's speed limit.
        dof, emf = self._motor_dofs(b)
        m.dof_damping[:] = b.dof_damping * self.damping_scale[i]
        m.dof_damping[dof] = (b.dof_damping[dof] - emf) * self.damping_scale[i] + emf * self.motor_strength[i]

    def _motor_dofs(self, m: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
        """Dof address of each actuated joint (table order, the same for every design) and
        the back-EMF part of its damping in the model (the MJCF's motor envelope; 0 if off)."""
        if self._emf_dof is None:
            dof = np.array([m.jnt_dofadr[m.joint(j).id] for j in self.joint_names])
            on = self._options.motor_envelope
            self._emf_dof = (dof, np.array([j.back_emf_damping if on else 0.0 for j in self.spec.joints]))
        return self._emf_dof

    def set_damping(self, ids: RobotIds, enabled: bool) -> None:
        """Put robots `ids` into (or out of) the damped safe state: the actuators' position
        gain is zeroed on those robots' models (velocity damping and torque limits stay), so
        the targets no longer matter; leaving it restores the design's (randomised) gains."""
        for i in np.atleast_1d(np.asarray(ids)):
            i = int(i)
            if self.damping_mode[i] != bool(enabled):
                self.damping_mode[i] = bool(enabled)
                self._apply_randomization(i)

    def actuator_gains(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """(kp, kd) per actuator of robot `i` as its model has them now (randomisation and
        damping mode included): what a feed-forward or velocity target must be scaled by."""
        m = self.models[i]
        return m.actuator_gainprm[:, 0].copy(), -m.actuator_biasprm[:, 2].copy()

    def set_motor_law(self, i: int, kp: np.ndarray, kd: np.ndarray, q_target: np.ndarray,
                      dq_target: np.ndarray, tau_ff: np.ndarray, tau_limit: np.ndarray) -> None:
        """Robot `i`'s actuators follow a per-cycle PD law at the joint, set anew each
        control period (a hardware-in-the-loop plant: each motor packet sets its law):

            tau = clip(tau_ff + kp·(q_target − q) + kd·(dq_target − qd), ±tau_limit)

        applied by MuJoCo on every physics step (the position actuator made affine: no gain
        on ctrl, the whole law in its bias), so `step`'s targets no longer matter. The law
        holds until the next call; `clear_motor_law` gives the model's own actuators back."""
        m = self.models[i]
        kp, kd = np.asarray(kp, dtype=np.float64), np.asarray(kd, dtype=np.float64)
        m.actuator_gainprm[:, 0] = 0.0
        m.actuator_biasprm[:, 0] = tau_ff + kp * np.asarray(q_target) + kd * np.asarray(dq_target)
        m.actuator_biasprm[:, 1] = -kp
        m.actuator_biasprm[:, 2] = -kd
        lim = np.abs(np.asarray(tau_limit, dtype=np.float64))
        m.actuator_forcerange[:, 0], m.actuator_forcerange[:, 1] = -lim, lim

    def clear_motor_law(self, i: int) -> None:
        """Robot `i` back to its design's position actuators (randomisation included)."""
        self.models[i].actuator_biasprm[:, 0] = 0.0
        self._apply_randomization(i)

    @staticmethod
    def _floor_id(m: mujoco.MjModel) -> int:
        return m.geom("floor").id

    def _draw(self, k: int) -> dict[str, np.ndarray]:
        """k domain-randomisation draws, every factor, from the randomisation stream."""
        r, u = self.cfg.randomization, self._rng.uniform
        return {"friction": u(*r.floor_friction, k), "added_mass": u(*r.added_base_mass_kg, k),
                "com_offset": u(*r.com_offset_m, (k, 3)), "motor_strength": u(*r.motor_strength, (k, self.nu)),
                "kp_scale": u(*r.kp_scale, (k, self.nu)), "damping_scale": u(*r.joint_damping_scale, k)}

    def randomize(self, ids: np.ndarray | None = None) -> None:
        """Domain-randomisation parameters for robots `ids` (no-op if disabled): new draws
        per robot, or with `streams` = k robot i's stream i % k, drawn once per seed."""
        r = self.cfg.randomization
        if not r.enabled:
            return
        ids = np.arange(self.n) if ids is None else np.asarray(ids)
        if r.streams:
            if self._dr_streams is None:
                self._dr_streams = self._draw(r.streams)
            draw = {name: v[ids % r.streams] for name, v in self._dr_streams.items()}
        else:
            draw = self._draw(len(ids))
        for name, v in draw.items():
            getattr(self, name)[ids] = v
        for i in ids:
            self._apply_randomization(int(i))

    def seed(self, seed: int) -> None:
        """Restart the domain-randomisation and push streams and the push clock from `seed`."""
        self._rng = np.random.default_rng([seed, 0])  # domain randomisation
        self._dr_streams = None  # shared draws (streams > 0)
        self._push_rng = np.random.default_rng([seed, 1])  # push stream
        self.step_count = 0

    @property
    def home_base_height(self) -> np.ndarray:
        """(N,) pelvis height of each robot's standing pose (its design's `home` keyframe)."""
        assert self._home_qpos is not None  # set_designs sets it
        return self._home_qpos[:, 2]

    def state_finite(self) -> np.ndarray:
        """(N,) True where the robot's physics state has no NaN/inf."""
        return np.asarray(np.isfinite(self._state).all(axis=1))

    # -- state ----------------------------------------------------------------------------
    def reset(self, ids: RobotIds | None = None, qpos: np.ndarray | None = None,
              qvel: np.ndarray | None = None) -> None:
        """Robots `ids` back to their design's standing pose at rest (or the given state).
        Simulation time is kept: it never jumps back."""
        ids = np.arange(self.n) if ids is None else np.asarray(ids)
        if len(ids) == 0:
            return
        m0 = self.models[0]
        assert self._home_qpos is not None  # set_designs sets it
        q = self._home_qpos[ids] if qpos is None else np.asarray(qpos).reshape(len(ids), m0.nq)
        v = np.zeros((len(ids), m0.nv)) if qvel is None else np.asarray(qvel).reshape(len(ids), m0.nv)
        self._state[ids, self._qpos0:self._qpos0 + m0.nq] = q
        self._state[ids, self._qvel0:self._qvel0 + m0.nv] = v
        self._ctrl[ids, :, :self.nu] = self.default_pose[ids, None, :]
        self._force_steps[ids] = 0
        self._sens[ids] = self._sensors_at(ids)
        self._readouts = None

    def _sensors_at(self, ids: np.ndarray) -> np.ndarray:
        """Sensor values of the current state (for readouts right after a reset)."""
        out = np.zeros((len(ids), self.models[0].nsensordata))
        d = self._datas[0]
        for k, i in enumerate(ids):
            m = self.models[i]
            mujoco.mj_setState(m, d, self._state[i], STATE_SPEC)
            d.ctrl[:] = self._ctrl[i, 0, :self.nu]
            mujoco.mj_forward(m, d)
            out[k] = d.sensordata
        return out

    def get_state(self) -> np.ndarray:
        return self._state.copy()

    # -- actions and perturbations --------------------------------------------------------
    def apply_force(self, ids: RobotIds, force: np.ndarray, duration_s: float) -> None:
        """A force (world frame, N) on the pelvis of robots `ids` for `duration_s`."""
        ids = np.asarray(ids)
        self._force[ids] = np.asarray(force, dtype=np.float64).reshape(-1, 3)
        self._force_steps[ids] = max(1, round(duration_s / self.control_dt))

    def kick(self, ids: RobotIds, velocity_xy: np.ndarray) -> None:
        """A velocity kick: add `velocity_xy` (m/s, world) to the pelvis of robots `ids`."""
        ids = np.asarray(ids)
        self._state[ids, self._qvel0:self._qvel0 + 2] += np.asarray(velocity_xy).reshape(-1, 2)
        self.last_push[ids] = np.asarray(velocity_xy).reshape(-1, 2)
        self.push_active[ids] = True
        self._readouts = None

    def _scheduled_pushes(self) -> None:
        p = self.cfg.push
        self.push_active[:] = False
        if p.interval_s <= 0:
            return
        every = max(1, round(p.interval_s / self.control_dt))
        first = every if p.first_s is None else round(p.first_s / self.control_dt)
        if self.step_count < first or (self.step_count - first) % every != 0:
            return
        if p.shared:  # one draw per stream (the same random numbers as one push for all when 1)
            v = (self._push_rng.uniform(-1, 1, (p.streams, 2)) * p.max_velocity_mps)[np.arange(self.n) % p.streams]
        else:
            v = self._push_rng.uniform(-1, 1, (self.n, 2)) * p.max_velocity_mps
        self.kick(np.arange(self.n), v)

    def step(self, targets: np.ndarray) -> Readouts:
        """Advance every robot one control period with joint position targets (N, nu)."""
        self._ctrl[:, :, :self.nu] = np.asarray(targets, dtype=np.float64)[:, None, :]
        forcing = self._force_steps > 0
        any_force = bool(forcing.any())
        if any_force or self._xfrc_dirty:  # skip the xfrc columns while no push is on
            self._ctrl[:, :, self._xfrc] = np.where(forcing[:, None], self._force, 0.0)[:, None, :]
            self._force_steps[forcing] -= 1
            self._xfrc_dirty = any_force
        self._pool.rollout(
            self.models, self._datas, self._state, self._ctrl,
            control_spec=CONTROL_SPEC, skip_checks=True, nstep=self.decimation,
            initial_warmstart=self._warmstart, state=self._state_out, sensordata=self._sens_out,
        )
        self._state[:] = self._state_out[:, -1]
        self._sens[:] = self._sens_out[:, -1]
        self.step_count += 1
        self._readouts = None
        self._scheduled_pushes()
        return self.read()

    # -- readouts -------------------------------------------------------------------------
    def read(self) -> Readouts:
        """Readouts of the current state (cached until the state changes). Fancy indexing
        copies, so the arrays are the caller's to keep."""
        if self._readouts is not None:
            return self._readouts
        s, sens, n = self._state, self._sens, self.n
        qpos = s[:, self._qpos0:self._qpos0 + 7]
        quat = qpos[:, 3:7]
        rot = quat_to_mat(quat)
        v_world = s[:, self._qvel0:self._qvel0 + 3].copy()
        w_body = s[:, self._qvel0 + 3:self._qvel0 + 6].copy()  # free joint: body-frame angular
        qd = s[:, self._jvel_idx]
        tau = sens[:, self._s_tau]
        rt = rot.transpose(0, 2, 1)
        self._readouts = Readouts(
            time=s[:, 0].copy(),
            base_pos=qpos[:, 0:3].copy(),
            base_quat=quat.copy(),
            base_lin_vel_world=v_world,
            base_lin_vel_body=np.matmul(rt, v_world[:, :, None])[:, :, 0],
            base_ang_vel_body=w_body,
            base_ang_vel_world=np.matmul(rot, w_body[:, :, None])[:, :, 0],
            projected_gravity=-rot[:, 2, :],
            imu_acc=sens[:, self._s_acc].copy(),
            imu_quat=sens[:, self._s_quat].copy(),
            joint_pos=s[:, self._jpos_idx],
            joint_vel=qd,
            joint_torque=tau,
            joint_power=tau * qd,
            foot_pos=sens[:, self._s_foot_pos_idx].reshape(n, 2, 3),
            foot_vel=sens[:, self._s_foot_vel_idx].reshape(n, 2, 3),
            foot_force=sens[:, self._s_foot_force],
        )
        return self._readouts

    def close(self) -> None:
        """Stop the rollout thread pool."""
        if hasattr(self._pool, "close"):
            self._pool.close()
