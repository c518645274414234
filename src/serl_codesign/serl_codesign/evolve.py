"""SERL (paper Algorithm 1): warm-up PPO over random designs, then per evolution iteration
set designs -> N_it PPO iterations -> fitness from each individual's accumulated reward ->
next population (GA). The chunks, checkpoints and resume are run_loop's; this module adds the
GA's generations, the first population and the run's answer (best_design.json).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import IO

import numpy as np
import torch
from tqdm import tqdm

from serl_codesign.ga import GAConfig, GeneticAlgorithm, fitness_noise_test, history_fit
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
from serl_codesign.training import make_env, make_runner, train_cfg_for


def evolve(task: str, preset: Preset, seed: int, out: Path, resume: bool = False,
           stop_after_chunks: int | None = None, pushes: str = "shared", backend: str = "mujoco",
           device: str = "cpu") -> dict:
    """Run SERL into `out`; returns the best design. `stop_after_chunks` (tests) stops early
    as if killed after that many chunks were checkpointed. `pushes` (EnvConfig.pushes), both
    fair between individuals: `shared`, one push stream for all robots (2 pushes per chunk);
    `per_replica`, replica k of every individual gets push k (one stream per replica index,
    as the commands already are), so the teacher meets 16 times as many different pushes.
    Domain randomisation is fair too: replica k of every individual gets draw k for the
    whole chunk. The run stops at the preset's number of evolutions or when a stopping rule
    of the GA fires (`GeneticAlgorithm.stop_rule`; history.csv and best_design.json say which).
    `backend`/`device`: the engine (EnvConfig.backend), part of the run's identity."""
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(preset.torch_threads)
    ga = GeneticAlgorithm(GAConfig(population_size=preset.population_size,
                                   variance_threshold=preset.variance_threshold), seed=seed)
    warm_rng = np.random.default_rng([seed, 99])
    train_cfg = train_cfg_for(preset)
    ck = read_run_files(out, run_config(task, preset, seed, pushes, train_cfg, ga, backend), resume)
    run = start_run(task, preset, seed, out, pushes, ga, warm_rng, train_cfg, backend, device)
    if ck is not None:
        restore(run, ck)
    if not run_chunks(run, stop_after_chunks, chunk=_run_chunk):
        return {}
    return _finish(run)


def start_run(task: str, preset: Preset, seed: int, out: Path, pushes: str, ga: GeneticAlgorithm,
               warm_rng: np.random.Generator, train_cfg: dict, backend: str = "mujoco", device: str = "cpu") -> Run:
    """The GA's first population, the robots and a freshly seeded learner."""
    designs = ga.initial_population()
    torch.manual_seed(seed)  # the networks' initial weights
    env = make_env(preset, task, designs, seed=seed, pushes=pushes, fair_randomization=True, backend=backend,
                   device=device)
    runner = make_runner(env, train_cfg, log_dir=str(out / "tensorboard"))
    return Run(task, preset, seed, out, ga, warm_rng, env, runner, designs)


def _run_chunk(run: Run, log: IO[str], bar: tqdm) -> None:
    """One chunk: N_it PPO iterations on this chunk's population (random designs in the
    warm-up), its history row, then the next generation."""
    t0 = time.time()
    warm = run.chunk < run.warmup_chunks
    population = _chunk_population(run, warm)
    rewards, per_replica = train_chunk(run, population, log)
    noise = fitness_noise_test(per_replica)
    run.env_steps += run.preset.iterations_per_evolution * run.env.num_envs * run.preset.steps_per_env
    run.wall += time.time() - t0
    if not warm:
        run.stopped_by = run.ga.stop_rule(population, rewards, per_replica)
    run.history.append(history_row(run, "warmup" if warm else "evolution", population, rewards, noise))
    if not warm:
        run.designs = run.ga.next_generation(population, rewards)
        best = run.ga.best(population, rewards)
        bar.set_postfix(best=f"{best[0][0]:.2f}/{best[0][1]:.2f}", R=f"{rewards.mean():.2f}")
    else:
        bar.set_postfix(warmup=f"{run.chunk + 1}/{run.warmup_chunks}", R=f"{rewards.mean():.2f}")
    run.chunk += 1
    bar.update(1)


def _chunk_population(run: Run, warm: bool) -> np.ndarray:
    """The GA's designs, or in the warm-up a fresh random population on the GA's grid."""
    if not warm:
        return run.designs
    lo, hi = np.transpose(run.ga.cfg.gene_ranges)
    return run.ga.quantize(run.warm_rng.uniform(lo, hi, run.designs.shape))


def _finish(run: Run) -> dict:
    """teacher.pt, best_design.json and the plots of a run that reached its end."""
    run.runner.allow_save = True
    run.runner.save(str(run.out / "teacher.pt"), infos={"task": run.task, "seed": run.seed})
    best = answers(run.ga, [r for r in run.history if r["phase"] == "evolution"], run.seed)
    best.update({"stopped_by": run.stopped_by or "evolutions", "converged": run.stopped_by is not None,
                 "env_steps": run.env_steps, "wall_time_s": round(run.wall, 1), "peak_rss_mb": round(peak_rss_mb(), 1),
                 "task": run.task, "preset": run.preset.name, "seed": run.seed})
    (run.out / "best_design.json").write_text(json.dumps(best, indent=2))
    from serl_codesign.plots import plot_history

    plot_history(run.out / "history.csv", run.out, answers=best)
    return best


def answers(ga: GeneticAlgorithm, rows: list[dict], seed: int) -> dict:
    """best_design.json's two answers from the evolution rows of history.csv: the paper's
    rule (best individual of the last generation) and `history_fit` (the maximum of a
    surface fitted to the later generations, with its bootstrap interval). The top-level
    design, which sweep, evaluate, distill and bundle use, is history_fit's on the grid."""
    designs = [np.asarray(json.loads(r["designs"]), dtype=np.float64) for r in rows]
    rewards = [np.asarray(json.loads(r["rewards"]), dtype=np.float64) for r in rows]
    pop, rew = designs[-1], rewards[-1]
    (bt, bs), best_r = ga.best(pop, rew)
    fit = history_fit(designs, rewards, bounds=ga.cfg.gene_ranges, seed=seed)
    t, s = ga.quantize(np.array(fit.optimum))[0]
    mode_vals, counts = np.unique(pop, axis=0, return_counts=True)
    return {"thigh_m": round(float(t), 2), "shin_m": round(float(s), 2), "answer": "history_fit",
            "answer_note": "thigh_m / shin_m (what sweep, evaluate, distill and bundle use) are history_fit's "
                           "maximum on the 0.01 m grid; paper_rule is the best individual of the last generation",
            "paper_rule": {"thigh_m": round(float(bt), 2), "shin_m": round(float(bs), 2),
                           "fitness": float(best_r - rew.min() + ga.cfg.eps), "reward": float(best_r)},
            "history_fit": fit.to_dict((round(float(t), 2), round(float(s), 2))),
            "population_mode": np.round(mode_vals[np.argmax(counts)], 2).tolist(), "generations": len(rows)}
