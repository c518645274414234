"""The deployable observation o_t: one definition for training (batched engine readouts)
and deployment (single ROS messages), so the two cannot drift apart.

Layout for n actuated joints (`terms(n)`; Wow Orin's deployable layout, n = 9: 38 values):
body angular velocity (3) · projected gravity (3) · velocity command (3) · joint positions
relative to the default pose (n) · joint velocities (n) · last action (n) · gait clock
sin/cos (2). Scales follow unitree_rl_gym's G1. The comparison robots (10 joints) train on
the same layout with n = 10.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from wow_orin_description import load_robot
from wow_orin_policy.arrays import Array, namespace


def terms(num_joints: int) -> tuple[tuple[str, int], ...]:
    """The observation's terms and sizes for a robot with `num_joints` actuated joints."""
    return (
        ("base_ang_vel", 3),
        ("projected_gravity", 3),
        ("command", 3),
        ("joint_pos", num_joints),
        ("joint_vel", num_joints),
        ("last_action", num_joints),
        ("gait_phase", 2),
    )


def obs_dim(num_joints: int) -> int:
    return sum(n for _, n in terms(num_joints))


NUM_JOINTS = load_robot().num_joints  # Wow Orin's actuated joints (9): the deployable layout
TERMS = terms(NUM_JOINTS)
OBS_DIM = obs_dim(NUM_JOINTS)


@dataclass(frozen=True)
class ObservationConfig:
    """Scales, noise (uniform ± amplitude, in physical units) and the gait clock."""

    ang_vel_scale: float = 0.25
    command_scale: tuple[float, float, float] = (2.0, 2.0, 0.25)
    joint_pos_scale: float = 1.0
    joint_vel_scale: float = 0.05
    gait_period_s: float = 0.8
    noise_ang_vel: float = 0.2
    noise_gravity: float = 0.05
    noise_joint_pos: float = 0.01
    noise_joint_vel: float = 1.5

    def __post_init__(self) -> None:
        """Finite, positive scales and bounded noise (a bundle is untrusted input; messages
        name the field, never echo the value)."""
        scales = {"ang_vel_scale": self.ang_vel_scale, "joint_pos_scale": self.joint_pos_scale,
                  "joint_vel_scale": self.joint_vel_scale, "gait_period_s": self.gait_period_s}
        if not isinstance(self.command_scale, tuple) or len(self.command_scale) != 3:
            raise ValueError("command_scale must hold 3 numbers (vx, vy, yaw_rate)")
        scales.update({f"command_scale[{i}]": v for i, v in enumerate(self.command_scale)})
        for name, v in scales.items():
            lo, hi = (0.05, 10.0) if name == "gait_period_s" else (1e-6, 100.0)
            if not _finite_number(v) or not lo <= v <= hi:
                raise ValueError(f"{name} must be a number in [{lo:g}, {hi:g}]")
        for name in ("noise_ang_vel", "noise_gravity", "noise_joint_pos", "noise_joint_vel"):
            v = getattr(self, name)
            if not _finite_number(v) or not 0.0 <= v <= 10.0:
                raise ValueError(f"{name} must be a number in [0, 10]")

    @property
    def dim(self) -> int:
        return OBS_DIM

    def to_dict(self) -> dict:
        d = asdict(self)
        d["command_scale"] = list(self.command_scale)
        d["terms"] = [{"name": n, "size": s} for n, s in TERMS]
        d["dim"] = OBS_DIM
        return d

    @staticmethod
    def from_dict(d: dict) -> ObservationConfig:
        """Validated (ValueError naming the field); `terms`, if given, must be this layout."""
        keys = set(ObservationConfig.__dataclass_fields__)
        terms = d.get("terms", [])
        want = [{"name": n, "size": s} for n, s in TERMS]
        if terms and terms != want:
            raise ValueError(f"observation terms differ from this software's layout {list(TERMS)}")
        cfg = {k: v for k, v in d.items() if k in keys}
        if "command_scale" in cfg:
            c = cfg["command_scale"]
            if not isinstance(c, list | tuple) or len(c) != 3 or not all(_finite_number(x) for x in c):
                raise ValueError("command_scale must be a list of 3 numbers")
            cfg["command_scale"] = tuple(float(x) for x in c)
        return ObservationConfig(**cfg)


def _finite_number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def gravity_from_quat(quat: Array) -> Array:
    """Unit gravity in the body frame from (N, 4) w x y z orientation: R^T (0, 0, -1)."""
    w, x, y, z = quat[:, 0], quat[:, 1], quat[:, 2], quat[:, 3]
    return -namespace(quat).stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=1)


def gait_clock(phase: Array) -> Array:
    """(N,) phase in [0, 1) of the left leg -> (N, 2) sin/cos."""
    xp = namespace(phase)
    a = 2.0 * xp.pi * phase
    return xp.stack([xp.sin(a), xp.cos(a)], axis=1)


def build(cfg: ObservationConfig, ang_vel: Array, quat: Array, command: Array,
          joint_pos: Array, joint_vel: Array, default_pose: Array,
          last_action: Array, phase: Array,
          rng: np.random.Generator | Any = None) -> Array:
    """The (N, obs_dim(n)) float32 observation (Wow Orin: 38). `rng` adds the configured noise
    (training only). numpy arrays in (the robot, the C MuJoCo env), a numpy array out; torch
    tensors in (the GPU env; `rng` a torch.Generator on their device), a tensor out."""
    xp = namespace(ang_vel)
    ang_vel, quat = xp.atleast_2d(ang_vel), xp.atleast_2d(quat)
    joint_pos, joint_vel = xp.atleast_2d(joint_pos), xp.atleast_2d(joint_vel)
    gravity = gravity_from_quat(quat)
    dq = joint_pos - xp.atleast_2d(default_pose)
    qd = joint_vel
    if rng is not None:
        n = len(ang_vel)
        ang_vel = ang_vel + xp.uniform(rng, (n, 3)) * cfg.noise_ang_vel
        gravity = gravity + xp.uniform(rng, (n, 3)) * cfg.noise_gravity
        dq = dq + xp.uniform(rng, tuple(dq.shape)) * cfg.noise_joint_pos
        qd = qd + xp.uniform(rng, tuple(qd.shape)) * cfg.noise_joint_vel
    parts = (
        ang_vel * cfg.ang_vel_scale,
        gravity,
        xp.atleast_2d(command) * xp.asarray(cfg.command_scale),
        dq * cfg.joint_pos_scale,
        qd * cfg.joint_vel_scale,
        xp.atleast_2d(last_action),
        gait_clock(xp.atleast_1d(phase)),
    )
    n = len(ang_vel)
    return xp.astype(xp.concatenate([xp.broadcast_to(p, (n, p.shape[-1])) for p in parts], axis=1), xp.float32)


def from_readouts(cfg: ObservationConfig, readouts, command: Array, default_pose: Array,
                  last_action: Array, phase: Array, rng: np.random.Generator | Any = None) -> Array:
    """From the batched engine's readouts (numpy arrays, or the Warp engine's device tensors):
    the IMU's gyro and orientation, the joints."""
    return build(cfg, readouts.base_ang_vel_body, readouts.imu_quat, command, readouts.joint_pos,
                 readouts.joint_vel, default_pose, last_action, phase, rng)


def joint_arrays(joint_names: list[str], names: list[str], position, velocity) -> tuple[np.ndarray, np.ndarray]:
    """Reorder a JointState's fields into `joint_names` order; KeyError names a missing joint,
    ValueError a joint named twice (which of its values would be the measurement?)."""
    index = {n: i for i, n in enumerate(names)}
    if len(index) != len(names):
        twice = sorted({str(n)[:40] for n in names if names.count(n) > 1})
        raise ValueError(f"JointState names {', '.join(twice)[:100]} more than once")
    missing = [n for n in joint_names if n not in index]
    if missing:
        raise KeyError(f"JointState lacks joints {missing}"[:160])
    if len(position) != len(names) or len(velocity) != len(names):
        raise ValueError("JointState position/velocity length differs from its names")
    order = [index[n] for n in joint_names]
    return np.asarray(position, dtype=np.float64)[order], np.asarray(velocity, dtype=np.float64)[order]


def from_messages(cfg: ObservationConfig, joint_names: list[str], joint_state, imu, command: np.ndarray,
                  default_pose: np.ndarray, last_action: np.ndarray, phase: float) -> np.ndarray:
    """From one sensor_msgs/JointState and one sensor_msgs/Imu (what the policy node gets)."""
    q, qd = joint_arrays(joint_names, list(joint_state.name), joint_state.position, joint_state.velocity)
    o = imu.orientation
    w = imu.angular_velocity
    return build(cfg, np.array([[w.x, w.y, w.z]]), np.array([[o.w, o.x, o.y, o.z]]), command,
                 q[None], qd[None], default_pose, last_action, np.array([phase]))[0]
