"""One episode of a policy from a reset of every robot, and what it measured per robot:
the rollout that evaluate, compare, the per-command table, the sweeps and the student's
evaluation share."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from serl_codesign.env import SerlEnv
from wow_orin_policy.arrays import to_numpy

G = 9.81


def _unset() -> np.ndarray:
    """A field the rollout fills and a hand-built RolloutStats may leave out: empty."""
    return np.zeros(0)


@dataclass
class RolloutStats:
    """Per-env statistics of one episode from reset; an env stops counting when it falls,
    except `reward_with_resets`, which keeps counting through falls and auto-resets."""

    reward: np.ndarray  # (N,) accumulated reward until the first fall (the episode return)
    fell: np.ndarray  # (N,) bool
    vel_error: np.ndarray  # (N,) mean |v_xy - cmd_xy| while upright
    mean_vx: np.ndarray  # (N,) mean ground speed along the robot's heading while upright (heading_speed)
    mean_power: np.ndarray  # (N,) mean sum |tau qd| while upright, W
    distance: np.ndarray  # (N,) x travelled while upright
    # (N,) mean sum max(tau qd, 0) while upright, W: the motors' positive work only (no
    # regeneration), the comparison's COT (serl compare)
    mean_positive_power: np.ndarray = field(default_factory=_unset)
    # (N,) accumulated reward over the whole horizon, a fallen robot reset and counting on:
    # what the GA's fitness adds up during training (SerlEnv.reward_sum)
    reward_with_resets: np.ndarray = field(default_factory=_unset)
    velocity_rmse: float | None = None  # of a student's velocity estimate, m/s
    # Joint speed against the motor envelope's limit, over the control-step samples of
    # upright robots: per joint, samples with |qd| above the limit, the samples, peak |qd|.
    speed_over: np.ndarray = field(default_factory=_unset)  # (nu,)
    speed_samples: int = 0
    speed_peak: np.ndarray = field(default_factory=_unset)  # (nu,) rad/s
    yaw_rate_error: np.ndarray = field(default_factory=_unset)  # (N,) mean |yaw rate - commanded| while upright, rad/s
    mean_speed_xy: np.ndarray = field(default_factory=_unset)  # (N,) mean planar ground speed |v_xy| while upright, m/s


def heading_speed(base_quat: np.ndarray, vel_world: np.ndarray) -> np.ndarray:
    """(N,) ground speed along each robot's heading (its yaw), m/s. A robot that slowly turns
    while running stays 'forward' here; world x would count one that turned round as going
    backwards (a 20 s max_velocity rollout curves by more than 90 degrees)."""
    w, x, y, z = base_quat.T
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return vel_world[:, 0] * np.cos(yaw) + vel_world[:, 1] * np.sin(yaw)


def rollout(env: SerlEnv, policy, steps: int, settle_steps: int = 50) -> RolloutStats:
    """Run the deterministic policy `steps` control steps from a reset of every env."""
    n = env.num_envs
    env.reset_all()
    obs = env.get_observations()
    alive = np.ones(n, dtype=bool)
    reward = np.zeros(n)
    err, vx, power, count = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    positive, yaw_err, speed_xy = np.zeros(n), np.zeros(n), np.zeros(n)
    x0 = env.engine.read().base_pos[:, 0].copy()
    x_last = x0.copy()
    est_sq, est_n = 0.0, 0
    limit = np.array([j.velocity_limit for j in env.engine.spec.joints])
    over, peak, samples = np.zeros(len(limit), dtype=np.int64), np.zeros(len(limit)), 0
    if hasattr(policy, "reset"):
        policy.reset()
    with torch.inference_mode():
        for t in range(steps):
            action = policy(obs)
            v_hat = getattr(policy, "velocity_estimate", None)
            if v_hat is not None:  # both scaled like the privileged velocity
                d = (v_hat - obs["privileged"][:, :3]).cpu().numpy()[alive] / 2.0
                est_sq += float((d**2).sum())
                est_n += d.size
            obs, rew, dones, _ = env.step(action)
            if hasattr(policy, "reset"):
                policy.reset(dones)
            r = env.engine.read()
            reward += rew.cpu().numpy() * alive
            alive &= ~to_numpy(env.terminated)
            command = to_numpy(env.command)
            qd = np.abs(r.joint_vel[alive])
            over += (qd > limit).sum(axis=0)
            peak = np.maximum(peak, qd.max(axis=0, initial=0.0))
            samples += len(qd)
            if t >= settle_steps:
                m = alive
                err[m] += np.linalg.norm(r.base_lin_vel_body[m, :2] - command[m, :2], axis=1)
                vx[m] += heading_speed(r.base_quat[m], r.base_lin_vel_world[m])
                power[m] += np.abs(r.joint_power[m]).sum(axis=1)
                positive[m] += np.maximum(r.joint_power[m], 0.0).sum(axis=1)
                yaw_err[m] += np.abs(r.base_ang_vel_body[m, 2] - command[m, 2])
                speed_xy[m] += np.linalg.norm(r.base_lin_vel_world[m, :2], axis=1)
                count[m] += 1
            x_last[alive] = r.base_pos[alive, 0]
    c = np.maximum(count, 1)
    rmse = float(np.sqrt(est_sq / est_n)) if est_n else None
    return RolloutStats(reward, ~alive, err / c, vx / c, power / c, x_last - x0, mean_positive_power=positive / c,
                        reward_with_resets=to_numpy(env.reward_sum).copy(), velocity_rmse=rmse,
                        speed_over=over, speed_samples=samples, speed_peak=peak,
                        yaw_rate_error=yaw_err / c, mean_speed_xy=speed_xy / c)


def speed_limit_metrics(env: SerlEnv, runs: list[RolloutStats]) -> dict:
    """The motor envelope's speed limits against what the rollouts did: the fraction of joint
    samples above the joint's limit (all joints, all rollouts) and peak |qd| / limit per joint."""
    joints = env.engine.spec.joints
    over = sum((st.speed_over for st in runs), np.zeros(len(joints)))
    samples = sum(st.speed_samples for st in runs) * len(joints)
    peak = np.max([st.speed_peak for st in runs], axis=0)
    return {"speed_limit_excess_fraction": float(over.sum() / max(samples, 1)),
            "peak_speed_over_limit": {j.name: round(float(p / j.velocity_limit), 4)
                                      for j, p in zip(joints, peak, strict=True)},
            "speed_limit_rad_s": {j.name: round(j.velocity_limit, 4) for j in joints}}


def rollout_at(env: SerlEnv, policy, command, steps: int, seed: int, settle_steps: int = 50) -> RolloutStats:
    """`rollout` with every random stream re-seeded and the command held at `command`
    (vx, vy, yaw rate), or the task's own command stream when it is None."""
    env.seed(seed)
    env.fix_command(None if command is None else np.asarray(command, dtype=np.float64))
    return rollout(env, policy, steps, settle_steps)


def robot_mass(env: SerlEnv) -> np.ndarray:
    return np.array([m.body_mass.sum() for m in env.engine.models])
