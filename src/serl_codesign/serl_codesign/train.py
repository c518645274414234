"""`serl train`: PPO on one fixed robot (issue 17), no GA. The SERL run's settings unchanged
(the preset's networks, rollout, epochs and run length, the task's rewards and pushes, fair
domain randomisation), the same number of PPO iterations as a SERL run (warm-up +
evolutions x iterations per evolution) in the same chunks, each from a reset population and
streams re-seeded by (seed, chunk): `serl evolve`'s loop with the population held at the one
design. Writes run_config.json (with `robot` and `design`), history.csv, rsl_rl.log,
checkpoint.pt (for --resume) and teacher.pt, then train.json.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import torch

from serl_codesign.evolution import GAConfig, GeneticAlgorithm, fitness_noise_test
from serl_codesign.evolve import (
    _history_row,
    _read_run_files,
    _restore,
    _Run,
    _run_chunks,
    _run_config,
    _train_chunk,
    peak_rss_mb,
)
from serl_codesign.presets import Preset
from serl_codesign.training import make_env, make_runner, train_cfg_for
from wow_orin_description.robots import load_robot


def robot_design(robot: str, thigh: float | None = None, shin: float | None = None) -> tuple[float, float]:
    """The design to train: Wow Orin's table nominal unless `thigh`/`shin` are given (any design
    in its space); a fixed robot's own design (anything else is refused)."""
    spec = load_robot(robot)
    t = spec.nominal_thigh if thigh is None else thigh
    s = spec.nominal_shin if shin is None else shin
    return spec.check_design(t, s)


def train(robot: str, task: str, preset: Preset, seed: int, out: Path, design: tuple[float, float] | None = None,
          pushes: str = "per_replica", resume: bool = False, stop_after_chunks: int | None = None) -> dict:
    """Train the teacher of `robot` at `design` into `out`; returns train.json's content.
    `pushes` as `serl evolve --pushes` (the committed SERL runs: per_replica)."""
    design = robot_design(robot, *(design or (None, None)))
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(preset.torch_threads)
    # The GA only keeps evolve's run state and checkpoint format whole: it never selects here.
    ga = GeneticAlgorithm(GAConfig(population_size=preset.population_size,
                                   variance_threshold=preset.variance_threshold), seed=seed)
    train_cfg = train_cfg_for(preset)
    config = {**_run_config(task, preset, seed, pushes, train_cfg, ga), "robot": robot, "design": list(design),
              "mode": "train"}
    ck = _read_run_files(out, config, resume)
    designs = np.tile(np.asarray(design, dtype=np.float64), (preset.population_size, 1))
    torch.manual_seed(seed)
    env = make_env(preset, task, designs, seed=seed, pushes=pushes, fair_randomization=True, robot=robot)
    runner = make_runner(env, train_cfg, log_dir=str(out / "tensorboard"))  # as serl evolve: rsl_rl.log too
    run = _Run(task, preset, seed, out, ga, np.random.default_rng([seed, 99]), env, runner, designs)
    if ck is not None:
        _restore(run, ck)
        run.designs = designs
    if not _run_chunks(run, stop_after_chunks, chunk=_fixed_chunk):
        return {}
    run.runner.allow_save = True
    run.runner.save(str(out / "teacher.pt"), infos={"task": task, "seed": seed, "robot": robot})
    result = {"robot": robot, "task": task, "preset": preset.name, "seed": seed, "design": list(design),
              "ppo_iterations": run.chunk * preset.iterations_per_evolution, "env_steps": run.env_steps,
              "final_mean_reward": run.history[-1]["mean_reward"], "wall_time_s": round(run.wall, 1),
              "peak_rss_mb": round(peak_rss_mb(), 1)}
    (out / "train.json").write_text(json.dumps(result, indent=2))
    return result


def _fixed_chunk(run: _Run, log, bar) -> None:
    """One chunk of PPO iterations on the fixed design and its history row (phase `train`)."""
    t0 = time.time()
    rewards, per_replica = _train_chunk(run, run.designs, log)
    noise = fitness_noise_test(per_replica)
    run.env_steps += run.preset.iterations_per_evolution * run.env.num_envs * run.preset.steps_per_env
    run.wall += time.time() - t0
    run.history.append(_history_row(run, "train", run.designs, rewards, noise))
    run.chunk += 1
    bar.set_postfix(R=f"{rewards.mean():.2f}")
    bar.update(1)
