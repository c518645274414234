"""Building the teacher's environment and rsl_rl runner from a run directory's config,
so evolve, sweep, evaluate and distill all load the same teacher the same way."""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch
from rsl_rl.runners import OnPolicyRunner
from tqdm import tqdm

from serl_codesign.env import EnvConfig, SerlEnv
from serl_codesign.presets import Preset, get_preset, resolve_precision
from serl_codesign.runfiles import (
    BUILD_ERRORS,
    RunFileError,
    describe_error,
    read_best_design,
    read_run_config,
    teacher_checkpoint,
)
from serl_codesign.tasks import make_task
from serl_codesign.teacher import ppo_train_cfg
from wow_orin_runtime.command import progress


class SerlRunner(OnPolicyRunner):
    """OnPolicyRunner whose own end-of-learn checkpoints are skipped: SERL checkpoints
    once per evolution iteration with its full state (GA, history, optimizer). Its Adam runs
    the fused kernel: the same update rule in one pass over all parameters."""

    allow_save = False

    def __init__(self, env, train_cfg: dict, log_dir: str | None = None, device: str = "cpu") -> None:
        super().__init__(env, train_cfg, log_dir=log_dir, device=device)
        opt = self.alg.optimizer
        if type(opt) is torch.optim.Adam and not opt.defaults.get("fused"):
            params = [p for g in opt.param_groups for p in g["params"]]
            self.alg.optimizer = torch.optim.Adam(params, lr=opt.param_groups[0]["lr"], fused=True)

    def save(self, path: str, infos: dict | None = None) -> None:
        if self.allow_save:
            super().save(path, infos)

    def learn_quietly(self, iterations: int, log_file) -> None:
        """Run PPO iterations with rsl_rl's console report sent to `log_file`."""
        with contextlib.redirect_stdout(log_file):
            self.learn(iterations)
        self.current_learning_iteration += 1


def learn_with_progress(runner, iterations: int, log_path: Path, desc: str, chunk: int = 10) -> float:
    """rsl_rl `learn()` in chunks of `chunk` iterations: its console report goes to `log_path`,
    a progress bar with ETA to stderr. Returns the wall time in seconds."""
    t0 = time.time()
    with Path(log_path).open("w") as log, \
            tqdm(total=iterations, desc=desc, unit="it", file=sys.stderr, dynamic_ncols=True) as bar:
        done = 0
        while done < iterations:
            k = min(chunk, iterations - done)
            progress(f"in iterations {done + 1}-{done + k} of {iterations}")
            with contextlib.redirect_stdout(log):
                runner.learn(k)
            runner.current_learning_iteration += 1
            done += k
            bar.update(k)
    return time.time() - t0


def train_cfg_for(preset: Preset) -> dict:
    return ppo_train_cfg(list(preset.hidden_dims), preset.steps_per_env, preset.epochs, preset.mini_batches,
                         mixed_precision=resolve_precision(preset.precision) == "bf16")


def make_env(preset: Preset, task_name: str, designs: np.ndarray, seed: int, num_envs: int | None = None,
             envs_per_individual: int | None = None, randomize: bool = True,
             pushes: str = "shared", push_interval_s: float | None = None,
             fair_randomization: bool = False, robot: str = "wow_orin", commands: str = "shared",
             pushes_on: bool = True, backend: str = "mujoco", device: str = "cpu",
             host_noise: bool = False) -> SerlEnv:
    """`push_interval_s` overrides the task's push interval (phase 2 trains on more pushes).
    `pushes_on=False`: kicks of zero size (the push clock and observations as with pushes).
    `fair_randomization`: replica k of every individual gets randomisation draw k, held until
    the env is re-seeded (the GA's fair rule); else each robot its own, redrawn at resets.
    `robot`: wow_orin_description.registry.ROBOTS (a run's `robot_of`). `commands`: EnvConfig.commands.
    `backend`, `device`: the engine (EnvConfig.backend) and where it runs; `host_noise`:
    EnvConfig.host_noise."""
    from wow_orin_sim.config import RandomizationConfig

    r = envs_per_individual or preset.envs_per_individual
    n = num_envs or (len(designs) * r)
    dr = RandomizationConfig(enabled=randomize, streams=r if fair_randomization else 0)
    cfg = EnvConfig(num_envs=n, envs_per_individual=r, randomization=dr, pushes=pushes, robot=robot,
                    commands=commands, backend=backend, device=device, host_noise=host_noise)
    task = make_task(task_name)
    if push_interval_s is not None:
        if not push_interval_s > 0:
            raise ValueError(f"push interval must be > 0 s, got {push_interval_s}")
        task = dataclasses.replace(task, push_interval_s=push_interval_s)
    if not pushes_on:
        task = dataclasses.replace(task, push_max_velocity_mps=0.0)
    return SerlEnv(cfg, task, designs, seed=seed)


def make_runner(env: SerlEnv, train_cfg: dict, log_dir: str | None) -> SerlRunner:
    with open(os.devnull, "w") as devnull, contextlib.redirect_stdout(devnull):
        return SerlRunner(env, copy.deepcopy(train_cfg), log_dir=log_dir, device=env.device)


def load_run_config(run_dir: Path) -> dict:
    """RUN/run_config.json, checked (runfiles: one line for an empty or malformed file)."""
    return read_run_config(run_dir)


def load_teacher(run_dir: Path, env: SerlEnv) -> SerlRunner:
    """The trained teacher of a run, bound to `env` (any designs, any number of envs)."""
    rc = load_run_config(run_dir)
    ckpt = teacher_checkpoint(run_dir)  # torch.load(weights_only=True): tensors only, never code
    try:
        runner = make_runner(env, rc["train_cfg"], log_dir=None)
    except BUILD_ERRORS as e:  # names only project classes (checked), yet no network fits its values
        raise RunFileError(f"{run_dir / 'run_config.json'}: run config: train_cfg builds no learner "
                           f"({describe_error(e)})") from None
    try:
        runner.alg.actor.load_state_dict(ckpt["actor_state_dict"])
        runner.alg.critic.load_state_dict(ckpt["critic_state_dict"])
    except RuntimeError as e:  # another network's weights
        raise RunFileError(f"{run_dir / 'teacher.pt'}: the teacher does not fit the run's train_cfg "
                           f"({str(e).splitlines()[0][:160]})") from None
    return runner


def backend_of(run_dir: Path) -> str:
    """The engine a run trained on (run_config.json's `backend`; runs that predate it: mujoco)."""
    return str(load_run_config(run_dir).get("backend", "mujoco"))


def robot_of(run_dir: Path) -> tuple[str, tuple[float, float] | None]:
    """The robot a run trained and its fixed design (`serl train`); Wow Orin and None for a
    `serl evolve` run (its design is in best_design.json)."""
    rc = load_run_config(run_dir)
    d = rc.get("design")
    return rc.get("robot", "wow_orin"), (None if d is None else (float(d[0]), float(d[1])))


def design_of(run_dir: Path) -> dict:
    """The design a run answers, as best_design.json holds it: a `serl train` run's fixed design
    (phase 2 distils a deployment teacher trained there), else the GA's best_design.json."""
    _, fixed = robot_of(run_dir)
    if fixed is not None:
        return {"thigh_m": fixed[0], "shin_m": fixed[1], "answer": "the fixed design of serl train"}
    return read_best_design(run_dir)


def preset_of(run_dir: Path) -> tuple[Preset, str, int]:
    rc = load_run_config(run_dir)
    return get_preset(rc["preset"]), rc["task"], int(rc["seed"])
