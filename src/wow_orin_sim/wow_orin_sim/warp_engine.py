"""The batched engine on MuJoCo Warp: the same robots, designs, randomisation and readouts as
engine.BatchedEngine, stepped as one Warp model with one world per robot, on a CUDA GPU or on
Warp's CPU device.

The per-robot MjModels that BatchedEngine compiles and randomises stay the source of truth:
one Warp model carries every robot's design and randomisation in batched model fields (one
row per world, `BATCHED_FIELDS`), uploaded from those MjModels row by row whenever a robot's
model changes (a new design, a randomisation draw, the damped state, a motor law). The A1
envelope lives in the same fields (torque limits in `actuator_forcerange`, the speed limit's
back-EMF in `dof_damping`), so it is the same envelope. The physics state (time, qpos, qvel),
controls and sensors stay on the device; readouts are computed there as torch tensors
(`read_tensors`, what the env's MDP reads) and `read` gives them as numpy arrays (float64)
for the CPU-side consumers.
Warp computes in float32, so states agree with C MuJoCo's float64 up to chaos in contacts
(benchmarks/warp_parity.py measures by how much).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import mujoco
import mujoco_warp as mjw
import numpy as np
import torch
import warp as wp

from wow_orin_description.robot import RobotSpec
from wow_orin_sim.config import EngineConfig
from wow_orin_sim.engine import BatchedEngine, Readouts, RobotIds

# Model fields that differ per robot: between designs (geometry, mass, inertia and what is
# derived from them) and under randomisation or a motor law (friction, gains, limits, damping).
DESIGN_FIELDS = ("body_pos", "body_ipos", "body_mass", "body_inertia", "body_subtreemass", "body_invweight0",
                 "geom_pos", "geom_size", "geom_rbound", "geom_aabb", "dof_invweight0", "actuator_acc0",
                 "qpos0", "qpos_spring", "light_poscom0")
RANDOMIZED_FIELDS = ("geom_friction", "actuator_gainprm", "actuator_biasprm", "actuator_forcerange", "dof_damping")
BATCHED_FIELDS = DESIGN_FIELDS + RANDOMIZED_FIELDS
# MjModel float fields that differ between designs yet no Warp step reads: the keyframes (the
# engine resets from its own home poses) and two fields the Warp model does not have.
UNREAD_FIELDS = ("key_qpos", "key_ctrl", "key_qvel", "key_act", "key_mpos", "key_mquat", "key_time",
                 "dof_M0", "dof_length")

# Most contacts one geom pair can make (MuJoCo Warp's primitive colliders); pairs not listed: 8.
_PAIR_CONTACTS = {("plane", "box"): 4, ("plane", "capsule"): 2, ("plane", "sphere"): 1,
                  ("plane", "cylinder"): 4, ("plane", "ellipsoid"): 1, ("capsule", "capsule"): 2,
                  ("sphere", "sphere"): 1, ("capsule", "sphere"): 1, ("box", "box"): 8}
_EQ_ROWS = {mujoco.mjtEq.mjEQ_CONNECT: 3, mujoco.mjtEq.mjEQ_WELD: 6, mujoco.mjtEq.mjEQ_JOINT: 1,
            mujoco.mjtEq.mjEQ_TENDON: 1}


def _geom_kind(m: mujoco.MjModel, g: int) -> str:
    return mujoco.mjtGeom(m.geom_type[g]).name.removeprefix("mjGEOM_").lower()


def _contact_rows(m: mujoco.MjModel, condim: int) -> int:
    """Constraint rows of one contact: pyramidal 2 (condim - 1) (1 frictionless), elliptic condim."""
    if condim == 1:
        return 1
    return condim if m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC else 2 * (condim - 1)


def constraint_budget(m: mujoco.MjModel) -> tuple[int, int]:
    """(nconmax, njmax) per world: an upper bound on the contacts and constraint rows of `m`
    in any pose. Every geom pair that may collide (contype/conaffinity, explicit pairs) makes at
    most its colliders' number of contacts; the rows add every joint and tendon limit, every
    dof with friction loss and every equality. MuJoCo Warp's defaults are guesses that overflow
    on Wow Orin (two boxed feet and the pelvis on the floor)."""
    pairs: list[tuple[int, int, int]] = []  # (geom, geom, condim)
    ct, ca = m.geom_contype, m.geom_conaffinity
    for i in range(m.ngeom):
        for j in range(i + 1, m.ngeom):
            if m.geom_bodyid[i] != m.geom_bodyid[j] and ((ct[i] & ca[j]) or (ct[j] & ca[i])):
                pairs.append((i, j, int(max(m.geom_condim[i], m.geom_condim[j]))))
    pairs += [(int(m.pair_geom1[k]), int(m.pair_geom2[k]), int(m.pair_dim[k])) for k in range(m.npair)]
    ncon, rows = 0, 0
    for i, j, condim in pairs:
        a, b = sorted((_geom_kind(m, i), _geom_kind(m, j)), key=lambda k: (k != "plane", k))
        c = _PAIR_CONTACTS.get((a, b), _PAIR_CONTACTS.get((b, a), 8))
        ncon += c
        rows += c * _contact_rows(m, condim)
    rows += int(m.jnt_limited.sum()) + int(m.tendon_limited.sum())
    rows += int((m.dof_frictionloss > 0).sum()) + int((m.tendon_frictionloss > 0).sum())
    rows += sum(_EQ_ROWS.get(mujoco.mjtEq(t), 6) for t in m.eq_type)
    return max(ncon, 1), max(rows, 1)


def _quat_to_mat(q: torch.Tensor) -> torch.Tensor:
    """(N, 4) w x y z -> (N, 3, 3) body -> world rotation matrices."""
    w, x, y, z = q.unbind(1)
    return torch.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], dim=1).reshape(-1, 3, 3)


@dataclass(frozen=True)
class _Views:
    """Torch views (no copies) of the Warp data's arrays the engine reads and writes."""

    time: torch.Tensor  # (N,)
    qpos: torch.Tensor  # (N, nq)
    qvel: torch.Tensor  # (N, nv)
    ctrl: torch.Tensor  # (N, nu)
    xfrc: torch.Tensor  # (N, nbody, 6)
    warmstart: torch.Tensor  # (N, nv)
    sensors: torch.Tensor  # (N, nsensordata)
    overflow: torch.Tensor  # (N,) MuJoCo Warp's overflow bits per world


class WarpEngine(BatchedEngine):
    """BatchedEngine's robots stepped by MuJoCo Warp on `config.device` (cpu or cuda)."""

    def __init__(self, designs: np.ndarray, config: EngineConfig | None = None, seed: int = 0,
                 robot: RobotSpec | None = None):
        cfg = config or EngineConfig(backend="warp")
        self._dirty: set[int] = set()
        self._mw: mjw.Model | None = None
        self._graph: wp.Graph | None = None
        # The base's C MuJoCo objects (one thread) serve resets' sensors only.
        super().__init__(designs, dataclasses.replace(cfg, n_threads=1), seed=seed, robot=robot)
        wp.config.log_level = wp.LOG_WARNING  # not a line per kernel module loaded
        wp.init()
        if cfg.device == "cuda" and not wp.is_cuda_available():
            raise ValueError("device cuda: Warp finds no CUDA device (no GPU, or no NVIDIA driver for Warp's CUDA "
                             "version: docs/gpu.md#installing-for-cuda); use device cpu")
        self.device = cfg.device
        self._wp_device = wp.get_device(cfg.device)
        m0 = self.models[0]
        self.nconmax, self.njmax = constraint_budget(m0)
        with wp.ScopedDevice(self._wp_device):
            self._mw = mjw.put_model(m0, batch_sizes={f: self.n for f in BATCHED_FIELDS})
            self._wd = mjw.make_data(m0, nworld=self.n, nconmax=self.nconmax, njmax=self.njmax)
        d = self._wd
        self._v = _Views(time=wp.to_torch(d.time), qpos=wp.to_torch(d.qpos), qvel=wp.to_torch(d.qvel),
                         ctrl=wp.to_torch(d.ctrl), xfrc=wp.to_torch(d.xfrc_applied),
                         warmstart=wp.to_torch(d.qacc_warmstart), sensors=wp.to_torch(d.sensordata),
                         overflow=wp.to_torch(d.overflow))
        self._fields = {f: wp.to_torch(getattr(self._mw, f)) for f in BATCHED_FIELDS}
        tdev = self._v.qpos.device
        self._tdev = tdev
        self._jpos_t = torch.as_tensor(self._qadr, device=tdev)
        self._jvel_t = torch.as_tensor(self._vadr, device=tdev)
        self._sens_idx = {name: torch.as_tensor(np.r_[idx], device=tdev) for name, idx in (
            ("acc", self._s_acc), ("quat", self._s_quat), ("tau", self._s_tau), ("foot_pos", self._s_foot_pos_idx),
            ("foot_vel", self._s_foot_vel_idx), ("foot_force", self._s_foot_force))}
        self._dirty = set(range(self.n))
        self._flush_models()
        self._v.time.copy_(torch.from_numpy(self._state[:, 0]))
        self.reset()

    # -- the per-robot models into the batched fields ---------------------------------------
    def _apply_randomization(self, i: int) -> None:
        super()._apply_randomization(i)
        self._dirty.add(i)

    def set_motor_law(self, i: int, kp: np.ndarray, kd: np.ndarray, q_target: np.ndarray,
                      dq_target: np.ndarray, tau_ff: np.ndarray, tau_limit: np.ndarray) -> None:
        super().set_motor_law(i, kp, kd, q_target, dq_target, tau_ff, tau_limit)
        self._dirty.add(i)

    def set_designs(self, designs: np.ndarray, ids: np.ndarray | None = None) -> None:
        super().set_designs(designs, ids)
        self._dirty.update(range(self.n) if ids is None else (int(i) for i in np.atleast_1d(ids)))

    def _flush_models(self) -> None:
        """The changed robots' rows of every batched field, from their MjModels."""
        if not self._dirty or self._mw is None:
            return
        ids = np.array(sorted(self._dirty))
        rows = torch.as_tensor(ids, device=self._tdev)
        for name, view in self._fields.items():
            host = np.stack([getattr(self.models[i], name) for i in ids]).astype(np.float32)
            view[rows] = torch.from_numpy(host.reshape((len(ids), *view.shape[1:]))).to(self._tdev)
        self._dirty.clear()

    def nonuniform_fields(self) -> list[str]:
        """MjModel float fields that differ between the robots' models yet are neither batched
        nor unread by the step: empty when one Warp model carries every robot faithfully."""
        m0, out = self.models[0], []
        for name in dir(m0):
            v0 = getattr(m0, name, None)
            if (not isinstance(v0, np.ndarray) or v0.dtype.kind != "f" or name in BATCHED_FIELDS
                    or name in UNREAD_FIELDS):
                continue
            if any(not np.array_equal(getattr(m, name), v0) for m in self.models[1:]):
                out.append(name)
        return out

    # -- state ------------------------------------------------------------------------------
    def reset(self, ids: RobotIds | None = None, qpos: np.ndarray | None = None,
              qvel: np.ndarray | None = None) -> None:
        """As BatchedEngine.reset (the sensors of the reset state from C MuJoCo and the
        robots' own models), then the reset rows onto the device."""
        super().reset(ids, qpos, qvel)
        if self._mw is None:
            return
        ids = np.arange(self.n) if ids is None else np.asarray(ids)
        if len(ids) == 0:
            return
        nq, nv = self.models[0].nq, self.models[0].nv
        rows = torch.as_tensor(ids, device=self._tdev)
        v = self._v
        v.qpos[rows] = self._to_device(self._state[ids, self._qpos0:self._qpos0 + nq])
        v.qvel[rows] = self._to_device(self._state[ids, self._qvel0:self._qvel0 + nv])
        v.ctrl[rows] = self._to_device(self.default_pose[ids])
        v.sensors[rows] = self._to_device(self._sens[ids])

    def _to_device(self, a: np.ndarray) -> torch.Tensor:
        return torch.from_numpy(np.ascontiguousarray(a, dtype=np.float32)).to(self._tdev)

    def get_state(self) -> np.ndarray:
        """(N, 1 + nq + nv) time, qpos, qvel (BatchedEngine's layout; na = 0), float64."""
        v = self._v
        return torch.cat([v.time[:, None], v.qpos, v.qvel], dim=1).double().cpu().numpy()

    def state_finite(self) -> np.ndarray:
        return self.state_finite_tensor().cpu().numpy()

    def state_finite_tensor(self) -> torch.Tensor:
        """(N,) bool on the device: the robot's state has no NaN/inf."""
        v = self._v
        return torch.isfinite(v.qpos).all(1) & torch.isfinite(v.qvel).all(1)

    def overflowed(self) -> np.ndarray:
        """(N,) MuJoCo Warp's overflow bits of each world since its data was made (0: none)."""
        return self._v.overflow.cpu().numpy()

    def kick(self, ids: RobotIds, velocity_xy: np.ndarray) -> None:
        ids = np.asarray(ids)
        rows = torch.as_tensor(ids, device=self._tdev)
        self._v.qvel[rows, 0:2] += self._to_device(np.asarray(velocity_xy).reshape(-1, 2))
        self.last_push[ids] = np.asarray(velocity_xy).reshape(-1, 2)
        self.push_active[ids] = True
        self._readouts = None

    # -- stepping ---------------------------------------------------------------------------
    def _substeps(self) -> None:
        """K physics steps (one control period)."""
        for _ in range(self.decimation):
            mjw.step(self._mw, self._wd)

    def _advance(self) -> None:
        """One control period on the device: the warm start cleared (as `rollout`'s
        initial_warmstart of zeros does), then the K steps as a graph captured once (CUDA
        graph, or Warp's CPU replay of the recorded launches: no Python per kernel)."""
        self._v.warmstart.zero_()
        cuda = self._wp_device.is_cuda
        if cuda:  # torch's writes (targets, resets, model rows) before Warp's stream reads them
            torch.cuda.current_stream().synchronize()
        with wp.ScopedDevice(self._wp_device):
            if self._graph is None:
                with wp.ScopedCapture() as capture:
                    self._substeps()
                self._graph = capture.graph
            wp.capture_launch(self._graph)
            if cuda:  # and Warp's results before torch reads them
                wp.synchronize_stream(self._wp_device.stream)

    def step(self, targets: np.ndarray | torch.Tensor) -> Readouts:
        """`advance`, then the readouts as numpy arrays (`read`)."""
        self.advance(targets)
        return self.read()

    def advance(self, targets: np.ndarray | torch.Tensor) -> None:
        """Advance every robot one control period with joint position targets (N, nu), a numpy
        array or a tensor (on the device: no copy); no readouts are made (`read_tensors` gives
        them on the device)."""
        self._flush_models()
        t = targets if isinstance(targets, torch.Tensor) else torch.from_numpy(np.asarray(targets))
        self._v.ctrl.copy_(t)
        forcing = self._force_steps > 0
        any_force = bool(forcing.any())
        if any_force or self._xfrc_dirty:
            force = np.where(forcing[:, None], self._force, 0.0)
            self._v.xfrc[:, self._base_body, 0:3] = self._to_device(force)
            self._force_steps[forcing] -= 1
            self._xfrc_dirty = any_force
        self._advance()
        self.step_count += 1
        self._readouts = None
        self._scheduled_pushes()

    # -- readouts ---------------------------------------------------------------------------
    def read_tensors(self) -> dict[str, torch.Tensor]:
        """Readouts (Readouts' fields) as float32 tensors on the device, from the Warp data."""
        v, s, n = self._v, self._sens_idx, self.n
        qpos, qvel, sens = v.qpos, v.qvel, v.sensors
        quat = qpos[:, 3:7]
        rot = _quat_to_mat(quat)
        v_world, w_body = qvel[:, 0:3], qvel[:, 3:6]
        qd = qvel[:, self._jvel_t]
        tau = sens[:, s["tau"]]
        return {
            "time": v.time.clone(), "base_pos": qpos[:, 0:3].clone(), "base_quat": quat.clone(),
            "base_lin_vel_world": v_world.clone(),
            "base_lin_vel_body": torch.bmm(rot.transpose(1, 2), v_world[:, :, None])[:, :, 0],
            "base_ang_vel_body": w_body.clone(),
            "base_ang_vel_world": torch.bmm(rot, w_body[:, :, None])[:, :, 0],
            "projected_gravity": -rot[:, 2, :], "imu_acc": sens[:, s["acc"]], "imu_quat": sens[:, s["quat"]],
            "joint_pos": qpos[:, self._jpos_t], "joint_vel": qd, "joint_torque": tau, "joint_power": tau * qd,
            "foot_pos": sens[:, s["foot_pos"]].reshape(n, 2, 3), "foot_vel": sens[:, s["foot_vel"]].reshape(n, 2, 3),
            "foot_force": sens[:, s["foot_force"]],
        }

    def read(self) -> Readouts:
        """Readouts as numpy float64 arrays (cached until the state changes)."""
        if self._readouts is None:
            self._readouts = Readouts(**{k: t.double().cpu().numpy() for k, t in self.read_tensors().items()})
        return self._readouts
