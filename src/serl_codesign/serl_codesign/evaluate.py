"""`serl evaluate`: the teacher at the best design over fixed seeds (paper Table
"Performance Testing"): velocity tracking error, fall rate over 20 s episodes with pushes,
cost of transport COT = P / (m g v) with P the joint mechanical power, max velocity, Froude."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from serl_codesign.env import SerlEnv
from serl_codesign.runfiles import read_best_design, teacher_checkpoint
from serl_codesign.training import load_teacher, make_env, preset_of, robot_of

G = 9.81

# Commands off the forward axis (vx, vy, yaw rate) at which the locomotion teacher's falls
# are reported too: standing, backwards, sideways, turning, all inside the task's ranges.
OTHER_COMMANDS = {
    "stand": (0.0, 0.0, 0.0), "backward_0.2": (-0.2, 0.0, 0.0), "left_0.2": (0.3, 0.2, 0.0),
    "right_0.2": (0.3, -0.2, 0.0), "turn_left_0.5": (0.3, 0.0, 0.5), "turn_right_0.5": (0.3, 0.0, -0.5),
}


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
    mean_positive_power: np.ndarray | None = None
    # (N,) accumulated reward over the whole horizon, a fallen robot reset and counting on:
    # what the GA's fitness adds up during training (SerlEnv.reward_sum)
    reward_with_resets: np.ndarray | None = None
    velocity_rmse: float | None = None  # of a student's velocity estimate, m/s
    # Joint speed against the motor envelope's limit, over the control-step samples of
    # upright robots: per joint, samples with |qd| above the limit, the samples, peak |qd|.
    speed_over: np.ndarray | None = None  # (nu,)
    speed_samples: int = 0
    speed_peak: np.ndarray | None = None  # (nu,) rad/s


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
    positive = np.zeros(n)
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
                d = (v_hat - obs["privileged"][:, :3]).numpy()[alive] / 2.0
                est_sq += float((d**2).sum())
                est_n += d.size
            obs, rew, dones, _ = env.step(action)
            if hasattr(policy, "reset"):
                policy.reset(dones)
            r = env.engine.read()
            reward += rew.numpy() * alive
            alive &= ~env.terminated
            qd = np.abs(r.joint_vel[alive])
            over += (qd > limit).sum(axis=0)
            peak = np.maximum(peak, qd.max(axis=0, initial=0.0))
            samples += len(qd)
            if t >= settle_steps:
                m = alive
                err[m] += np.linalg.norm(r.base_lin_vel_body[m, :2] - env.command[m, :2], axis=1)
                vx[m] += heading_speed(r.base_quat[m], r.base_lin_vel_world[m])
                power[m] += np.abs(r.joint_power[m]).sum(axis=1)
                positive[m] += np.maximum(r.joint_power[m], 0.0).sum(axis=1)
                count[m] += 1
            x_last[alive] = r.base_pos[alive, 0]
    c = np.maximum(count, 1)
    rmse = float(np.sqrt(est_sq / est_n)) if est_n else None
    return RolloutStats(reward, ~alive, err / c, vx / c, power / c, x_last - x0, mean_positive_power=positive / c,
                        reward_with_resets=env.reward_sum.copy(), velocity_rmse=rmse,
                        speed_over=over, speed_samples=samples, speed_peak=peak)


def speed_limit_metrics(env: SerlEnv, runs: list[RolloutStats]) -> dict:
    """The motor envelope's speed limits against what the rollouts did: the fraction of joint
    samples above the joint's limit (all joints, all rollouts) and peak |qd| / limit per joint."""
    joints = env.engine.spec.joints
    over = sum(st.speed_over for st in runs)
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


def cost_of_transport(power: np.ndarray, mass: np.ndarray, vx: np.ndarray) -> np.ndarray:
    """COT = P / (m g v) per robot (v at least 1 mm/s)."""
    return power / (mass * G * np.maximum(vx, 1e-3))


def evaluate(run_dir: Path, speeds: tuple[float, ...] = (0.25, 0.5, 0.75), num_envs: int = 64,
             seed: int = 12345, design: tuple[float, float] | None = None, episode_s: float | None = None) -> dict:
    """Each robot meets its own pushes (`per_robot`): 64 robots x 4 pushes per episode, not the
    4 pushes that one stream shared by all of them would give."""
    run_dir = Path(run_dir)
    preset, task, _ = preset_of(run_dir)
    robot, fixed = robot_of(run_dir)
    best = {} if fixed else read_best_design(run_dir)
    teacher_checkpoint(run_dir)  # checked before the robots are built (load_teacher reads it again)
    design = design or fixed or (best["thigh_m"], best["shin_m"])
    designs = np.tile(np.asarray(design, dtype=np.float64), (num_envs, 1))
    env = make_env(preset, task, designs, seed=seed, envs_per_individual=1, pushes="per_robot", robot=robot)
    runner = load_teacher(run_dir, env)
    policy = runner.get_inference_policy()
    steps = env.max_episode_length if episode_s is None else int(round(episode_s / env.dt))  # 20 s, pushes every 5 s
    out: dict = {"task": task, "design": list(design), "num_envs": num_envs, "seed": seed,
                 "episode_s": steps * env.dt, "tracking": {}}
    mass = robot_mass(env)
    if task == "max_velocity":
        speeds = (1.0,)  # trained with the constant 'go' command only: nothing to track
    falls, runs = [], []
    for v in speeds:
        st = rollout_at(env, policy, (v, 0.0, 0.0), steps, seed)
        runs.append(st)
        up = ~st.fell
        cot = cost_of_transport(st.mean_power[up], mass[up], st.mean_vx[up])
        out["tracking"][f"{v:.2f}"] = {
            "tracking_error_mps": float(np.mean(st.vel_error[up])) if up.any() else None,
            "mean_vx_mps": float(np.mean(st.mean_vx[up])) if up.any() else None,
            "fall_rate": float(np.mean(st.fell)), "cot": float(np.median(cot)) if up.any() else None}
        falls.append(np.mean(st.fell))
    at = out["tracking"].get("0.50", next(iter(out["tracking"].values())))
    out["tracking_error_mps"] = at["tracking_error_mps"] if task != "max_velocity" else None
    out["fall_rate"] = float(np.mean(falls))
    out["cot"] = at["cot"]
    # Maximum flat-ground velocity: the 'go' command of max_velocity, or the fastest tracked
    # command (the rollout above, same seed and command); Froude number v^2 / (g l) with l the
    # leg length (thigh + shin).
    vmax = out["tracking"][f"{max(speeds):.2f}"]["mean_vx_mps"] or 0.0
    out["max_velocity_mps"] = vmax
    if task != "max_velocity":  # off the forward axis, and the task's own random command stream
        other = {name: rollout_at(env, policy, cmd, steps, seed) for name, cmd in OTHER_COMMANDS.items()}
        out["fall_rate_by_command"] = {name: float(np.mean(st.fell)) for name, st in other.items()}
        task_st = rollout_at(env, policy, None, steps, seed)
        out["fall_rate_task_commands"] = float(np.mean(task_st.fell))
        runs += [*other.values(), task_st]
    out["froude"] = vmax**2 / (G * (design[0] + design[1]))
    out.update(speed_limit_metrics(env, runs))
    for k in ("wall_time_s", "env_steps", "peak_rss_mb"):
        out[k] = best.get(k)
    (run_dir / "metrics.json").write_text(json.dumps(out, indent=2))
    return out
