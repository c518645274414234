"""SERL (paper Algorithm 1): warm-up PPO over random designs, then per evolution iteration
set designs -> N_it PPO iterations -> fitness from each individual's accumulated reward ->
next population (GA). Checkpoint per evolution iteration; `resume` continues a killed run
to the same history as an uninterrupted one: every chunk of PPO iterations starts from a
reset population and re-seeded streams, and the checkpoint holds the full learner state.
"""

from __future__ import annotations

import csv
import json
import resource
import sys
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from serl_codesign.evolution import (
    HISTORY_FIELDS,
    GAConfig,
    GeneticAlgorithm,
    design_spread,
    fitness_noise_test,
    generation_summary,
    history_fit,
)
from serl_codesign.presets import Preset
from serl_codesign.runfiles import evolve_checkpoint, read_json
from serl_codesign.training import make_env, make_runner, train_cfg_for


def _chunk_seed(seed: int, chunk: int) -> int:
    return seed * 100_003 + chunk


def _write_history(path: Path, rows: list[dict]) -> None:
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=HISTORY_FIELDS)
        w.writeheader()
        w.writerows(rows)


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _check_resumable(before: dict, now: dict, out: Path) -> None:
    """A resumed run must be the run it continues. Only the number of evolution iterations may
    differ, so that a finished run can be extended: every chunk depends on (seed, chunk) alone,
    so the extension equals a run started with the larger number."""
    now = json.loads(json.dumps(now))  # tuples as the saved file has them: lists
    old_defaults = {"pushes": "shared", "randomization": "per_robot"}  # runs from before these keys
    for key in ("task", "preset", "seed", "pushes", "randomization", "preset_values"):
        a, b = before.get(key, old_defaults.get(key)), now[key]
        if key == "preset_values" and isinstance(a, dict):
            a, b = {**a, "num_evolutions": None}, {**b, "num_evolutions": None}
        if a != b:
            raise ValueError(f"--resume with {key}={now[key]!r}, but {out} was started with {key}={before.get(key)!r}")


def evolve(task: str, preset: Preset, seed: int, out: Path, resume: bool = False,
           stop_after_chunks: int | None = None, pushes: str = "shared") -> dict:
    """Run SERL into `out`; returns the best design. `stop_after_chunks` (tests) stops early
    as if killed after that many chunks were checkpointed. `pushes` (EnvConfig.pushes), both
    fair between individuals: `shared`, one push stream for all robots (2 pushes per chunk);
    `per_replica`, replica k of every individual gets push k (one stream per replica index,
    as the commands already are), so the teacher meets 16 times as many different pushes.
    Domain randomisation is fair too: replica k of every individual gets draw k for the
    whole chunk. The run stops at the preset's number of evolutions or when a stopping rule
    of the GA fires (`GeneticAlgorithm.stop_rule`; history.csv and best_design.json say which)."""
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(preset.torch_threads)
    ga = GeneticAlgorithm(GAConfig(population_size=preset.population_size,
                                   variance_threshold=preset.variance_threshold), seed=seed)
    warm_rng = np.random.default_rng([seed, 99])
    train_cfg = train_cfg_for(preset)
    run_config = {"task": task, "preset": preset.name, "seed": seed, "pushes": pushes, "randomization": "per_replica",
                  "preset_values": preset.to_dict(), "train_cfg": train_cfg, "ga": ga.cfg.to_dict()}
    config_path = out / "run_config.json"
    ckpt_path = out / "checkpoint.pt"
    ck = None  # run files read and checked before anything is written
    if resume and config_path.exists():
        _check_resumable(read_json(config_path, "run config"), run_config, out)
    if resume and ckpt_path.exists():
        ck = evolve_checkpoint(ckpt_path)  # torch.load(weights_only=True): tensors and containers only
    config_path.write_text(json.dumps(run_config, indent=2))

    designs = ga.initial_population()
    torch.manual_seed(seed)  # the networks' initial weights
    env = make_env(preset, task, designs, seed=seed, pushes=pushes, fair_randomization=True)
    runner = make_runner(env, train_cfg, log_dir=str(out / "tensorboard"))
    history: list[dict] = []
    chunk, env_steps, wall = 0, 0, 0.0
    stopped_by: str | None = None
    if ck is not None:
        runner.alg.load(ck["alg"], None, True)
        runner.alg.learning_rate = ck["learning_rate"]
        for g in runner.alg.optimizer.param_groups:
            g["lr"] = ck["learning_rate"]
        runner.current_learning_iteration = ck["learning_iteration"]
        ga.load_state_dict(ck["ga"])
        warm_rng.bit_generator.state = ck["warm_rng"]
        designs, history = np.asarray(ck["designs"]), ck["history"]
        chunk, env_steps, wall = ck["chunk"], ck["env_steps"], ck["wall_time_s"]
        stopped_by = ck.get("stopped_by")  # a stopped run stays stopped, as it would uninterrupted

    n_warm = -(-preset.warmup_iterations // preset.iterations_per_evolution)
    total = n_warm + preset.num_evolutions
    steps_per_chunk = preset.iterations_per_evolution * env.num_envs * preset.steps_per_env
    log = (out / "rsl_rl.log").open("a")
    bar = tqdm(total=total, initial=chunk, desc=f"SERL {task}/{preset.name}", unit="chunk",
               file=sys.stderr, dynamic_ncols=True)
    chunks_run = 0
    while chunk < total and stopped_by is None:
        t0 = time.time()
        warm = chunk < n_warm
        lo, hi = np.transpose(ga.cfg.gene_ranges)
        population = ga.quantize(warm_rng.uniform(lo, hi, designs.shape)) if warm else designs
        s = _chunk_seed(seed, chunk)
        torch.manual_seed(s)
        env.seed(s)
        env.set_population(population)
        env.begin_fitness()
        runner.learn_quietly(preset.iterations_per_evolution, log)
        rewards = env.individual_rewards()
        per_replica = env.reward_sum.reshape(len(population), -1)
        noise = fitness_noise_test(per_replica)
        env_steps += steps_per_chunk
        wall += time.time() - t0
        if not warm:
            stopped_by = ga.stop_rule(population, rewards, per_replica)
        row = {"iteration": chunk, "phase": "warmup" if warm else "evolution", "env_steps": env_steps,
               "wall_time_s": round(wall, 2), **generation_summary(population, rewards, ga.cfg.eps),
               "designs": json.dumps(np.round(population, 2).tolist()),
               "rewards": json.dumps(np.round(rewards, 5).tolist()),
               "design_spread_m": round(design_spread(population), 4),
               "fitness_noise_std": "" if noise is None else round(noise["noise_std"], 5),
               "noise_p": "" if noise is None else round(noise["p_value"], 4), "stop_rule": stopped_by or ""}
        history.append({k: row[k] for k in HISTORY_FIELDS})
        if not warm:
            designs = ga.next_generation(population, rewards)
            best = ga.best(population, rewards)
            bar.set_postfix(best=f"{best[0][0]:.2f}/{best[0][1]:.2f}", R=f"{rewards.mean():.2f}")
        else:
            bar.set_postfix(warmup=f"{chunk + 1}/{n_warm}", R=f"{rewards.mean():.2f}")
        chunk += 1
        bar.update(1)
        torch.save({"alg": runner.alg.save(), "learning_rate": runner.alg.learning_rate,
                    "learning_iteration": runner.current_learning_iteration, "ga": ga.state_dict(),
                    "warm_rng": warm_rng.bit_generator.state, "designs": designs.tolist(), "history": history,
                    "chunk": chunk, "env_steps": env_steps, "wall_time_s": wall, "stopped_by": stopped_by},
                   ckpt_path)
        _write_history(out / "history.csv", history)
        chunks_run += 1
        if stop_after_chunks is not None and chunks_run >= stop_after_chunks:
            bar.close()
            return {}
    bar.close()
    log.close()
    runner.allow_save = True
    runner.save(str(out / "teacher.pt"), infos={"task": task, "seed": seed})
    best = answers(ga, [r for r in history if r["phase"] == "evolution"], seed)
    best.update({"stopped_by": stopped_by or "evolutions", "converged": stopped_by is not None,
                 "env_steps": env_steps, "wall_time_s": round(wall, 1), "peak_rss_mb": round(peak_rss_mb(), 1),
                 "task": task, "preset": preset.name, "seed": seed})
    (out / "best_design.json").write_text(json.dumps(best, indent=2))
    from serl_codesign.plots import plot_history

    plot_history(out / "history.csv", out, answers=best)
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
