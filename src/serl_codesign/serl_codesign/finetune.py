"""`serl finetune`: PPO on the distilled student's action head, the rest of the student frozen.

Distillation copies a teacher that sees the true base velocity. Right after a push the
student's estimate lags by a few hundred milliseconds, and the teacher's action for the true
velocity is not the best action for what the student can know (the teacher itself, fed the
student's estimate, falls about as often as the student). Here the student's estimator and
GRU stay as distilled, so v̂_t keeps meaning velocity (the policy node's /odom) and the
features y_t stay what they were, while PPO (rsl_rl) retrains the head y_t -> action on the
task reward, critic warm-started from the teacher's. Because the frozen part runs inside the
environment wrapper, y_t is an ordinary observation for PPO: no recurrent minibatches.
"""

from __future__ import annotations

import contextlib
import copy
import os
from pathlib import Path
from typing import Any

import numpy as np
import torch
from rsl_rl.env import VecEnv
from rsl_rl.runners import OnPolicyRunner
from tensordict import TensorDict

from serl_codesign.distill import (
    INTERRUPTED_HINT,
    eval_stats,
    load_teacher_weights,
    load_widened,
    refuse_student_overlap,
    save_student,
    student_runner,
)
from serl_codesign.env import SerlEnv
from serl_codesign.run_loop import peak_rss_mb
from serl_codesign.runfiles import student_checkpoint, teacher_checkpoint
from serl_codesign.student import StudentModel
from serl_codesign.training import learn_with_progress, load_run_config, make_env, preset_of
from wow_orin_runtime.command import progress

LATENT = "latent"  # the obs group PPO's actor sees: the frozen student's y_t


class FrozenFeatureEnv(VecEnv):
    """A SerlEnv whose observations gain `latent` = y_t of the frozen student, stepped once
    per control step and reset where an episode ended (as the policy node does)."""

    def __init__(self, env: SerlEnv, student: StudentModel) -> None:
        self.env, self.student = env, student
        self._obs: TensorDict | None = None

    def __getattr__(self, name: str) -> Any:
        return getattr(self.env, name)

    def _with_latent(self, obs: TensorDict) -> TensorDict:
        with torch.no_grad():
            obs[LATENT] = self.student.get_latent(obs)  # SerlEnv builds a fresh TensorDict each step
        return obs

    def get_observations(self) -> TensorDict:
        if self._obs is None:
            self.student.reset()
            self._obs = self._with_latent(self.env.get_observations())
        return self._obs

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict[str, Any]]:
        obs, rew, dones, extras = self.env.step(actions)
        self.student.reset(dones)
        self._obs = self._with_latent(obs)
        return self._obs, rew, dones, extras


def finetune_cfg(teacher_cfg: dict, student_cfg: dict, steps_per_env: int, learning_rate: float) -> dict:
    algorithm = copy.deepcopy(teacher_cfg["algorithm"])
    # A fixed, small step: the adaptive schedule would raise it while the warm start is still close.
    algorithm.update({"learning_rate": learning_rate, "entropy_coef": 0.0, "schedule": "fixed"})
    return {
        "num_steps_per_env": steps_per_env,
        "save_interval": 10**9,
        "obs_groups": {"actor": [LATENT], "critic": list(teacher_cfg["obs_groups"]["critic"])},
        "algorithm": algorithm,
        "actor": {"class_name": "MLPModel", "hidden_dims": list(student_cfg["hidden_dims"]),
                  "activation": student_cfg["activation"], "obs_normalization": False,
                  "distribution_cfg": copy.deepcopy(student_cfg["distribution_cfg"])},
        "critic": copy.deepcopy(teacher_cfg["critic"]),
    }


def finetune(run_dir: Path, init_from: Path, iterations: int, out_dir: Path, num_envs: int = 512,
             seed: int = 0, learning_rate: float = 1e-4) -> dict:
    """PPO on the head of the student in `init_from` (a distill student.pt); writes a student.pt
    of the same layout and distill_metrics.json (same evaluation as `serl distill`)."""
    if iterations < 1:
        raise ValueError(f"--iterations must be >= 1, got {iterations}")
    run_dir, out_dir = Path(run_dir), Path(out_dir)
    preset, task, _ = preset_of(run_dir)
    rc = load_run_config(run_dir)
    prev = student_checkpoint(init_from)  # every input read and checked before anything is written
    teacher_ck = teacher_checkpoint(run_dir)
    t, s = prev["design"]
    refuse_student_overlap(run_dir, out_dir, Path(init_from))
    torch.manual_seed(seed)
    torch.set_num_threads(preset.torch_threads)

    env = make_env(preset, task, np.array([[t, s]]), seed=seed, envs_per_individual=num_envs, pushes="per_robot")
    distilled = student_runner(env, prev, Path(init_from))
    with open(os.devnull, "w") as devnull, contextlib.redirect_stdout(devnull):
        load_teacher_weights(distilled, teacher_ck, run_dir)
    student, teacher = distilled.alg.get_policy(), distilled.alg.teacher
    load_widened(student, dict(prev["student_state_dict"]))
    out_dir.mkdir(parents=True, exist_ok=True)  # every input is read and checked
    progress(hint=INTERRUPTED_HINT)
    student.eval()
    for p in student.parameters():
        p.requires_grad_(False)
    wrapped = FrozenFeatureEnv(env, student)
    cfg = finetune_cfg(rc["train_cfg"], prev["cfg"]["student"], preset.steps_per_env, learning_rate)
    with open(os.devnull, "w") as devnull, contextlib.redirect_stdout(devnull):
        runner = OnPolicyRunner(wrapped, copy.deepcopy(cfg), log_dir=str(out_dir / "tensorboard"), device="cpu")
    runner.alg.actor.mlp.load_state_dict(student.mlp.state_dict())
    runner.alg.critic.load_state_dict(teacher_ck["critic_state_dict"])
    wall = learn_with_progress(runner, iterations, out_dir / "rsl_rl.log", "finetune")
    progress("in the final evaluation")
    student.mlp.load_state_dict(runner.alg.actor.mlp.state_dict())
    state = student.state_dict()
    res = {"design": [t, s], "iterations": int(prev.get("iterations", 0)), "finetune_iterations":
           int(prev.get("finetune_iterations", 0)) + iterations, "wall_time_s": round(wall, 1),
           "env_steps": iterations * num_envs * preset.steps_per_env, "peak_rss_mb": round(peak_rss_mb(), 1),
           **eval_stats(preset, task, (t, s), student, teacher, seed)}
    save_student(out_dir, {"student_state_dict": state, "cfg": prev["cfg"], "design": [t, s],
                           "iterations": res["iterations"], "finetune_iterations": res["finetune_iterations"]}, res)
    return res
