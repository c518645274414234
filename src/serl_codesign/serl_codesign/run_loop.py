"""The run loop that `serl evolve` and `serl train` share, and the run files it keeps:
run_config.json (what --resume compares), checkpoint.pt (the full learner state, per chunk)
and history.csv (one row per chunk). Every chunk of PPO iterations starts from a reset
population and streams re-seeded by (seed, chunk) alone, so a killed run resumed from its
checkpoint ends with the history of an uninterrupted one. distill and finetune take the
peak-memory figure from here too.
"""

from __future__ import annotations

import csv
import json
import resource
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
import torch
from tqdm import tqdm

from serl_codesign.ga import HISTORY_FIELDS, GeneticAlgorithm, design_spread, generation_summary
from serl_codesign.presets import Preset
from serl_codesign.runfiles import BUILD_ERRORS, RunFileError, describe_error, evolve_checkpoint, read_json
from serl_codesign.tasks import make_task
from wow_orin_policy.arrays import to_numpy
from wow_orin_runtime.command import held, progress


def chunk_seed(seed: int, chunk: int) -> int:
    return seed * 100_003 + chunk


def write_history(path: Path, rows: list[dict]) -> None:
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=HISTORY_FIELDS)
        w.writeheader()
        w.writerows(rows)


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def check_resumable(before: dict, now: dict, out: Path) -> None:
    """A resumed run must be the run it continues. Only the number of evolution iterations may
    differ, so that a finished run can be extended: every chunk depends on (seed, chunk) alone,
    so the extension equals a run started with the larger number. The update's precision is a
    speed setting, not the run's identity: a run started as "bf16" (the former default)
    resumes as "auto", and on another CPU (changing the update's last bits). The backend is
    its identity (another engine: other physics in float32 or float64); its device is not. The
    task's tracking kernel is too: a task whose reward changed is another run."""
    now = json.loads(json.dumps(now))  # tuples as the saved file has them: lists
    old_defaults: dict[str, Any] = {"pushes": "shared", "randomization": "per_robot"}  # older runs lack these
    old_defaults |= {"robot": "wow_orin", "design": None, "draws": "fair"}  # evolve runs (serl train writes them)
    old_defaults["backend"] = "mujoco"  # runs from before the Warp backend
    old_defaults["tracking_sigma"] = 0.25  # every task's kernel before locomotion_deploy sharpened its own
    for key in ("task", "preset", "seed", "pushes", "randomization", "preset_values", "robot", "design", "draws",
                "backend", "tracking_sigma"):
        a, b = before.get(key, old_defaults.get(key)), now.get(key, old_defaults.get(key))
        if key == "preset_values" and isinstance(a, dict):
            a, b = ({**(v or {}), "num_evolutions": None, "precision": None} for v in (a, b))
        if a != b:
            raise ValueError(f"--resume with {key}={now.get(key)!r}, but {out} was started with "
                             f"{key}={before.get(key)!r}")


@dataclass
class Run:
    """One SERL run: its settings, live objects and progress (what a chunk advances and
    checkpoint.pt holds)."""

    task: str
    preset: Preset
    seed: int
    out: Path
    ga: GeneticAlgorithm
    warm_rng: np.random.Generator
    env: Any
    runner: Any
    designs: np.ndarray
    history: list[dict] = field(default_factory=list)
    chunk: int = 0
    env_steps: int = 0
    wall: float = 0.0
    stopped_by: str | None = None

    @property
    def warmup_chunks(self) -> int:
        return -(-self.preset.warmup_iterations // self.preset.iterations_per_evolution)


ChunkStep = Callable[["Run", IO[str], tqdm], None]  # one chunk: (run, rsl_rl.log, progress bar)


def run_config(task: str, preset: Preset, seed: int, pushes: str, train_cfg: dict, ga: GeneticAlgorithm,
               backend: str = "mujoco") -> dict:
    """run_config.json: what --resume compares (`check_resumable`)."""
    return {"task": task, "preset": preset.name, "seed": seed, "pushes": pushes, "randomization": "per_replica",
            "preset_values": preset.to_dict(), "train_cfg": train_cfg, "ga": ga.cfg.to_dict(), "backend": backend,
            "tracking_sigma": make_task(task).tracking_sigma}


def read_run_files(out: Path, config: dict, resume: bool) -> dict | None:
    """With `resume`, the saved run config is checked and checkpoint.pt read, both before
    anything is written; then run_config.json is (re)written. Returns the checkpoint or None."""
    config_path = out / "run_config.json"
    ckpt_path = out / "checkpoint.pt"
    ck = None
    if resume and config_path.exists():
        check_resumable(read_json(config_path, "run config"), config, out)
    if resume and ckpt_path.exists():
        ck = evolve_checkpoint(ckpt_path)  # torch.load(weights_only=True): tensors and containers only
    config_path.write_text(json.dumps(config, indent=2))
    return ck


# checkpoint.pt: `checkpoint` writes what `restore` reads; keep the two in step.
def checkpoint(run: Run) -> dict:
    return {"alg": run.runner.alg.save(), "learning_rate": run.runner.alg.learning_rate,
            "learning_iteration": run.runner.current_learning_iteration, "ga": run.ga.state_dict(),
            "warm_rng": run.warm_rng.bit_generator.state, "designs": run.designs.tolist(), "history": run.history,
            "chunk": run.chunk, "env_steps": run.env_steps, "wall_time_s": run.wall, "stopped_by": run.stopped_by}


def restore(run: Run, ck: dict) -> None:
    """The checkpoint's state into the fresh run; a checkpoint that does not fit it (another
    network, another GA) is one RunFileError line."""
    try:
        _load_state(run, ck)
    except BUILD_ERRORS as e:
        raise RunFileError(f"{run.out / 'checkpoint.pt'}: evolve checkpoint does not fit this run "
                           f"({describe_error(e)})") from None


def _load_state(run: Run, ck: dict) -> None:
    runner = run.runner
    runner.alg.load(ck["alg"], None, True)
    runner.alg.learning_rate = ck["learning_rate"]
    for g in runner.alg.optimizer.param_groups:
        g["lr"] = ck["learning_rate"]
    runner.current_learning_iteration = ck["learning_iteration"]
    run.ga.load_state_dict(ck["ga"])
    run.warm_rng.bit_generator.state = ck["warm_rng"]
    run.designs, run.history = np.asarray(ck["designs"]), ck["history"]
    run.chunk, run.env_steps, run.wall = ck["chunk"], ck["env_steps"], ck["wall_time_s"]
    run.stopped_by = ck.get("stopped_by")  # a stopped run stays stopped, as it would uninterrupted


def run_chunks(run: Run, stop_after_chunks: int | None, chunk: ChunkStep, total: int | None = None) -> bool:
    """The chunks left, each checkpointed with history.csv; False when `stop_after_chunks`
    stopped the run early. rsl_rl's console report goes to rsl_rl.log, a progress bar to stderr.
    `chunk(run, log, bar)` runs one chunk (`serl evolve`: the GA's generation; `serl train`: a fixed design).
    `total`: the run's number of chunks (default: warm-up + the preset's evolutions)."""
    total = total if total is not None else run.warmup_chunks + run.preset.num_evolutions
    with (run.out / "rsl_rl.log").open("a") as log, \
            tqdm(total=total, initial=run.chunk, desc=f"SERL {run.task}/{run.preset.name}", unit="chunk",
                 file=sys.stderr, dynamic_ncols=True) as bar:
        chunks_run = 0
        while run.chunk < total and run.stopped_by is None:
            progress(f"in chunk {run.chunk + 1}/{total} ({run.chunk} checkpointed)", "continue with --resume")
            chunk(run, log, bar)
            with held():  # a signal waits for a whole checkpoint
                torch.save(checkpoint(run), run.out / "checkpoint.pt")
                write_history(run.out / "history.csv", run.history)
                progress(f"after chunk {run.chunk}/{total} ({run.chunk} checkpointed)")
            chunks_run += 1
            if stop_after_chunks is not None and chunks_run >= stop_after_chunks:
                return False
    return True


def train_chunk(run: Run, population: np.ndarray, log) -> tuple[np.ndarray, np.ndarray]:
    """PPO on `population` from streams seeded by (seed, chunk) alone, so a resumed run
    repeats the chunk exactly; returns each individual's reward and the per-replica sums."""
    s = chunk_seed(run.seed, run.chunk)
    torch.manual_seed(s)
    run.env.seed(s)
    run.env.set_population(population)
    run.env.begin_fitness()
    run.runner.learn_quietly(run.preset.iterations_per_evolution, log)
    return run.env.individual_rewards(), to_numpy(run.env.reward_sum).reshape(len(population), -1)


def history_row(run: Run, phase: str, population: np.ndarray, rewards: np.ndarray, noise: dict | None) -> dict:
    row = {"iteration": run.chunk, "phase": phase, "env_steps": run.env_steps,
           "wall_time_s": round(run.wall, 2), **generation_summary(population, rewards, run.ga.cfg.eps),
           "designs": json.dumps(np.round(population, 2).tolist()),
           "rewards": json.dumps(np.round(rewards, 5).tolist()),
           "design_spread_m": round(design_spread(population), 4),
           "fitness_noise_std": "" if noise is None else round(noise["noise_std"], 5),
           "noise_p": "" if noise is None else round(noise["p_value"], 4), "stop_rule": run.stopped_by or ""}
    return {k: row[k] for k in HISTORY_FIELDS}
