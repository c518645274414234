"""`serl train`: PPO on one fixed robot, no GA. The SERL run's settings unchanged
(the preset's networks, rollout, epochs and run length, the task's rewards and pushes, fair
domain randomisation), the same number of PPO iterations as a SERL run (warm-up +
evolutions x iterations per evolution) in the same chunks, each from a reset population and
streams re-seeded by (seed, chunk): `serl evolve`'s loop (run_loop) with the population held at the
one design. Writes run_config.json (with `robot` and `design`), history.csv, rsl_rl.log,
checkpoint.pt (for --resume) and teacher.pt, then train.json.

A deployment teacher departs from that, each by an option: `iterations`, a PPO budget of its
own; `draws="per_robot"`, commands, pushes and randomisation drawn per robot instead of by
the GA's fair rule (no individuals to be fair between); `eval_every`, the learning curve
(learning_curve.py) every that many chunks.
"""

from __future__ import annotations

import functools
import json
import time
from pathlib import Path

import numpy as np
import torch

from serl_codesign.ga import GAConfig, GeneticAlgorithm, fitness_noise_test
from serl_codesign.learning_curve import LearningCurve, plot_learning_curve
from serl_codesign.presets import Preset
from serl_codesign.run_loop import (
    Run,
    history_row,
    peak_rss_mb,
    read_run_files,
    restore,
    run_chunks,
    run_config,
    train_chunk,
)
from serl_codesign.runfiles import RunFileError, evolve_checkpoint
from serl_codesign.training import SerlRunner, make_env, make_runner, train_cfg_for
from wow_orin_description.registry import load_robot


def robot_design(robot: str, thigh: float | None = None, shin: float | None = None) -> tuple[float, float]:
    """The design to train: Wow Orin's table nominal unless `thigh`/`shin` are given (any design
    in its space); a fixed robot's own design (anything else is refused)."""
    spec = load_robot(robot)
    t = spec.nominal_thigh if thigh is None else thigh
    s = spec.nominal_shin if shin is None else shin
    return spec.check_design(t, s)


DRAWS = ("fair", "per_robot")


def train(robot: str, task: str, preset: Preset, seed: int, out: Path, design: tuple[float, float] | None = None,
          pushes: str = "per_replica", resume: bool = False, stop_after_chunks: int | None = None,
          iterations: int | None = None, draws: str = "fair", eval_every: int = 0, eval_episodes: int = 128,
          eval_episode_s: float = 10.0, backend: str = "mujoco", device: str = "cpu",
          warm_start: Path | None = None) -> dict:
    """Train the teacher of `robot` at `design` into `out`; returns train.json's content.
    `pushes` as `serl evolve --pushes` (the committed SERL runs: per_replica); `draws`
    per_robot overrides it (and the fair randomisation and commands). `iterations`: total PPO
    iterations, rounded up to whole chunks (default: a SERL run's). `warm_start`: another run's
    checkpoint.pt whose actor and critic weights start this run (its optimizer, counters and
    random streams start fresh; the network must be the same)."""
    design = robot_design(robot, *(design or (None, None)))
    if draws not in DRAWS:
        raise ValueError(f"draws must be one of {DRAWS}, got {draws!r}")
    if iterations is not None and iterations < 1:
        raise ValueError(f"iterations must be >= 1, got {iterations}")
    per_robot = draws == "per_robot"
    pushes = "per_robot" if per_robot else pushes
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(preset.torch_threads)
    # The GA only keeps evolve's run state and checkpoint format whole: it never selects here.
    ga = GeneticAlgorithm(GAConfig(population_size=preset.population_size,
                                   variance_threshold=preset.variance_threshold), seed=seed)
    train_cfg = train_cfg_for(preset)
    it = preset.iterations_per_evolution
    chunks = (preset.warmup_iterations + it - 1) // it + preset.num_evolutions if iterations is None \
        else (iterations + it - 1) // it
    config = {**run_config(task, preset, seed, pushes, train_cfg, ga, backend), "robot": robot, "design": list(design),
              "mode": "train", "draws": draws, "ppo_iterations": chunks * it}
    if per_robot:
        config["randomization"] = "per_robot"
    if warm_start is not None:
        config["warm_start"] = str(warm_start)
    start = None if warm_start is None else (Path(warm_start), evolve_checkpoint(warm_start))  # checked first
    ck = read_run_files(out, config, resume)
    designs = np.tile(np.asarray(design, dtype=np.float64), (preset.population_size, 1))
    torch.manual_seed(seed)
    env = make_env(preset, task, designs, seed=seed, pushes=pushes, fair_randomization=not per_robot, robot=robot,
                   commands="per_robot" if per_robot else "shared", backend=backend, device=device)
    runner = make_runner(env, train_cfg, log_dir=str(out / "tensorboard"))  # as serl evolve: rsl_rl.log too
    run = Run(task, preset, seed, out, ga, np.random.default_rng([seed, 99]), env, runner, designs)
    if ck is not None:
        restore(run, ck)
        run.designs = designs
    elif start is not None:
        load_weights(runner, start[1], start[0])
    chunk = _fixed_chunk
    if eval_every:
        curve = _curve(out, preset, task, design, robot, eval_episodes, eval_episode_s)
        curve.truncate(run.chunk)
        chunk = functools.partial(_chunk_with_curve, curve=curve, every=eval_every)
    if not run_chunks(run, stop_after_chunks, chunk=chunk, total=chunks):
        return {}
    run.runner.allow_save = True
    run.runner.save(str(out / "teacher.pt"), infos={"task": task, "seed": seed, "robot": robot})
    result = {"robot": robot, "task": task, "preset": preset.name, "seed": seed, "design": list(design), "draws": draws,
              "ppo_iterations": run.chunk * preset.iterations_per_evolution, "env_steps": run.env_steps,
              "final_mean_reward": run.history[-1]["mean_reward"], "wall_time_s": round(run.wall, 1),
              "peak_rss_mb": round(peak_rss_mb(), 1)}
    (out / "train.json").write_text(json.dumps(result, indent=2))
    return result


def load_weights(runner: SerlRunner, start: dict, path: Path) -> None:
    """A warm start: the actor and critic of another run's checkpoint, nothing else."""
    try:
        runner.alg.load(start["alg"], {"actor": True, "critic": True}, True)
    except (RuntimeError, KeyError) as e:
        raise RunFileError(f"{path}: the warm start's networks do not fit this run "
                           f"({str(e).splitlines()[0][:160]})") from None


def _curve(out: Path, preset: Preset, task: str, design: tuple[float, float], robot: str, episodes: int,
           episode_s: float) -> LearningCurve:
    """The learning curve's robots: `episodes` of the design, per-robot pushes and draws."""
    from serl_codesign.learning_curve import CURVE_SEED

    designs = np.tile(np.asarray(design, dtype=np.float64), (episodes, 1))
    env = make_env(preset, task, designs, seed=CURVE_SEED, envs_per_individual=1, pushes="per_robot", robot=robot)
    return LearningCurve(out / "learning_curve.csv", env, int(round(episode_s / env.dt)))


def _chunk_with_curve(run: Run, log, bar, curve: LearningCurve, every: int) -> None:
    """One chunk, then a learning-curve point when the chunk count reaches a multiple of `every`."""
    _fixed_chunk(run, log, bar)
    if run.chunk % every == 0:
        it = run.chunk * run.preset.iterations_per_evolution
        row = curve.record(run.runner.get_inference_policy(), run.chunk, it, run.env_steps, run.wall)
        plot_learning_curve(curve.path, run.out / "learning_curve.png")
        print(json.dumps({k: row[k] for k in ("env_steps", "worst_class_fall_rate", "worst_class",
                                              "worst_moving_tracking_error_mps")}), file=log, flush=True)


def _fixed_chunk(run: Run, log, bar) -> None:
    """One chunk of PPO iterations on the fixed design and its history row (phase `train`)."""
    t0 = time.time()
    rewards, per_replica = train_chunk(run, run.designs, log)
    noise = fitness_noise_test(per_replica)
    run.env_steps += run.preset.iterations_per_evolution * run.env.num_envs * run.preset.steps_per_env
    run.wall += time.time() - t0
    run.history.append(history_row(run, "train", run.designs, rewards, noise))
    run.chunk += 1
    bar.set_postfix(R=f"{rewards.mean():.2f}")
    bar.update(1)
