"""The Warp backend against the MuJoCo backend (benchmarks/warp_parity.py, the suite's parity test).

Warp computes in float32 and contacts are chaotic, so trajectories are compared over short
open-loop windows and the closed-loop behaviour by its statistics:

- windows: both backends' robots (4 designs across the design space, with and without domain
  randomisation, the same draws) set to the same state, then the same joint targets for
  `WINDOW_S`: the targets a committed teacher gave on the MuJoCo backend in closed loop,
  replayed open loop on Warp. Errors: joint positions (rad), base position (m) and base
  orientation (rad), the maximum over the window;
- rollout: the teacher in closed loop on each backend from the same reset for `ROLLOUT_S`, at
  a forward command, under the same observation noise (the host's numpy stream on both):
  mean episode return per step and fall rate per design.

Every design runs in one Warp model (one world per robot), so the Warp kernels are compiled
once for all of them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from serl_codesign.env import SerlEnv
from serl_codesign.rollout import rollout_at
from serl_codesign.training import load_teacher, make_env, preset_of

DESIGNS = ((0.20, 0.20), (0.20, 0.40), (0.40, 0.20), (0.33, 0.34))  # corners of the space and the nominal
WINDOW_S = 0.2
ROLLOUT_S = 2.0
COMMAND = (0.5, 0.0, 0.0)
SEED = 2024
# Tolerances (stated in docs/gpu.md): per design a window's largest error and the rollout's
# mean reward relative to the MuJoCo backend's; the fall rate pooled over the designs (a
# design's own, over `replicas` robots, is reported: with 8 robots one fall is 0.125).
TOLERANCE = {"joint_pos_rad": 0.05, "base_pos_m": 0.01, "base_rot_rad": 0.03,
             "reward_rel": 0.15, "fall_rate_pooled": 0.15}


@dataclass
class PairedEnvs:
    """The same robots (designs, seed, randomisation draws) on both backends."""

    mujoco: SerlEnv
    warp: SerlEnv
    randomized: bool


def paired_envs(run_dir: Path, replicas: int, randomized: bool, device: str = "cpu") -> PairedEnvs:
    preset, task, _ = preset_of(run_dir)
    designs = np.repeat(np.asarray(DESIGNS, dtype=np.float64), replicas, axis=0)

    def env(backend: str) -> SerlEnv:  # the same observation noise too (EnvConfig.host_noise)
        return make_env(preset, task, designs, seed=SEED, envs_per_individual=1, randomize=randomized,
                        pushes="per_robot", backend=backend, device=device if backend == "warp" else "cpu",
                        host_noise=True)

    return PairedEnvs(env("mujoco"), env("warp"), randomized)


def _rotation_angle(qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
    """(N,) angle between two orientations (w x y z quaternions), rad."""
    dot = np.abs(np.sum(qa * qb, axis=1)) / (np.linalg.norm(qa, axis=1) * np.linalg.norm(qb, axis=1))
    return 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))


def _record(env: SerlEnv, policy, steps: int) -> tuple[np.ndarray, list[np.ndarray], np.ndarray]:
    """The teacher in closed loop on `env` (MuJoCo) from a reset: per step the joint targets,
    the state before the step, and whether a robot was done (fell or timed out) at that step."""
    env.seed(SEED)
    env.fix_command(np.asarray(COMMAND))
    env.reset_all()
    obs = env.get_observations()
    targets, states, dones = [], [], []
    with torch.inference_mode():
        for _ in range(steps):
            action = policy(obs)
            states.append(env.engine.get_state())
            targets.append(env.targets(action.cpu().numpy().astype(np.float64)))
            obs, _, done, _ = env.step(action)
            dones.append(done.cpu().numpy())
    return np.asarray(targets), states, np.asarray(dones)


def window_errors(pair: PairedEnvs, policy, starts_s: tuple[float, ...] = (0.0, 1.0)) -> dict[str, np.ndarray]:
    """Per robot, the largest error over the open-loop windows starting at `starts_s`."""
    mj, wa = pair.mujoco, pair.warp
    k = int(round(WINDOW_S / mj.dt))
    starts = [int(round(s / mj.dt)) for s in starts_s]
    targets, states, dones = _record(mj, policy, max(starts) + k)
    n, nq = mj.num_envs, mj.engine.models[0].nq
    err = {name: np.zeros(n) for name in ("joint_pos_rad", "base_pos_m", "base_rot_rad")}
    valid = np.ones(n, dtype=bool)
    for s0 in starts:
        valid &= ~dones[s0:s0 + k].any(axis=0)
        for e in (mj.engine, wa.engine):
            st = states[s0]
            e.reset(np.arange(n), qpos=st[:, 1:1 + nq], qvel=st[:, 1 + nq:])
        for t in range(s0, s0 + k):
            a, b = mj.engine.step(targets[t]), wa.engine.step(targets[t])
            err["joint_pos_rad"] = np.maximum(err["joint_pos_rad"], np.abs(a.joint_pos - b.joint_pos).max(axis=1))
            err["base_pos_m"] = np.maximum(err["base_pos_m"], np.linalg.norm(a.base_pos - b.base_pos, axis=1))
            err["base_rot_rad"] = np.maximum(err["base_rot_rad"], _rotation_angle(a.base_quat, b.base_quat))
    return {**err, "valid": valid}


def rollout_figures(pair: PairedEnvs, policy) -> dict[str, dict[str, np.ndarray]]:
    """Per backend and robot: the episode return per step (until a fall) and whether it fell."""
    steps = int(round(ROLLOUT_S / pair.mujoco.dt))
    out = {}
    for name, env in (("mujoco", pair.mujoco), ("warp", pair.warp)):
        st = rollout_at(env, policy, COMMAND, steps, SEED)
        out[name] = {"reward_per_step": st.reward / steps, "fell": st.fell.astype(np.float64)}
    return out


def _per_design(values: np.ndarray, replicas: int, how: str = "max") -> list[float]:
    v = values.reshape(len(DESIGNS), replicas)
    return [round(float(x), 6) for x in (v.max(axis=1) if how == "max" else v.mean(axis=1))]


def parity(run_dir: Path, replicas: int = 8, device: str = "cpu") -> dict:
    """Both conditions (randomisation off and on): per design the window errors (max over
    replicas) and the rollout's mean reward per step and fall rate on each backend; `ok` when
    every figure is within TOLERANCE."""
    t0 = time.time()
    result: dict = {"designs": [list(d) for d in DESIGNS], "replicas": replicas, "window_s": WINDOW_S,
                    "rollout_s": ROLLOUT_S, "command": list(COMMAND), "tolerance": TOLERANCE, "device": device,
                    "teacher": str(run_dir), "conditions": {}}
    ok = True
    for randomized in (False, True):
        pair = paired_envs(run_dir, replicas, randomized, device)
        policy = load_teacher(run_dir, pair.mujoco).get_inference_policy()
        w = window_errors(pair, policy)
        r = rollout_figures(pair, policy)
        cond: dict = {name: _per_design(np.where(w["valid"], w[name], 0.0), replicas) for name in
                      ("joint_pos_rad", "base_pos_m", "base_rot_rad")}
        cond["windows_valid"] = int(w["valid"].sum())
        for backend in ("mujoco", "warp"):
            cond[f"reward_per_step_{backend}"] = _per_design(r[backend]["reward_per_step"], replicas, "mean")
            cond[f"fall_rate_{backend}"] = _per_design(r[backend]["fell"], replicas, "mean")
        cond["reward_rel_error"] = [round(abs(a - b) / max(abs(a), 1e-9), 6) for a, b in
                                    zip(cond["reward_per_step_mujoco"], cond["reward_per_step_warp"], strict=True)]
        cond["fall_rate_error"] = [round(abs(a - b), 6) for a, b in
                                   zip(cond["fall_rate_mujoco"], cond["fall_rate_warp"], strict=True)]
        cond["fall_rate_pooled_error"] = round(abs(float(np.mean(r["mujoco"]["fell"]))
                                                   - float(np.mean(r["warp"]["fell"]))), 6)
        cond["overflow_worlds"] = int((pair.warp.engine.overflowed() != 0).sum())  # type: ignore[attr-defined]
        within = {k: bool(np.max(cond[k if k in cond else f"{k}_error"]) <= tol) for k, tol in TOLERANCE.items()}
        cond["within_tolerance"] = within
        ok &= all(within.values()) and cond["overflow_worlds"] == 0
        result["conditions"]["randomized" if randomized else "nominal"] = cond
        for env in (pair.mujoco, pair.warp):
            env.engine.close()
    result["ok"] = bool(ok)
    result["wall_s"] = round(time.time() - t0, 1)
    return result
