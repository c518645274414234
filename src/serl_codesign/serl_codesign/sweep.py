"""`serl sweep`: the trained teacher's reward on every design of the grid (the paper's
base3D / speed3D figures), next to the GA's answer. `--retrain` trains a fresh policy per
design on a coarse grid (the expensive check)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from serl_codesign.evaluate import rollout
from serl_codesign.training import load_teacher, make_env, make_runner, preset_of


def quadratic_optimum(values: np.ndarray, grid: np.ndarray) -> tuple[int, int, np.ndarray]:
    """Grid cell maximising a least-squares quadratic response surface of the reward.

    Each cell's reward is an average over a few finite episodes, so the raw argmax of a
    broad plateau is mostly noise; the fitted surface keeps the trend (and is what the
    paper's smooth base3D / speed3D surfaces suggest)."""
    t, s = np.meshgrid(values, values, indexing="ij")
    x = np.stack([np.ones(t.size), t.ravel(), s.ravel(), t.ravel() ** 2, s.ravel() ** 2, (t * s).ravel()], 1)
    coef, *_ = np.linalg.lstsq(x, grid.ravel(), rcond=None)
    fit = (x @ coef).reshape(grid.shape)
    i, j = np.unravel_index(np.argmax(fit), grid.shape)
    return int(i), int(j), fit


def sweep(run_dir: Path, retrain: bool = False, replicas: int = 16, episode_s: float = 10.0,
          seed: int = 777, pushes: str = "per_replica") -> dict:
    """`pushes` (EnvConfig.pushes): per_replica by default, so that a cell's replicas meet
    different pushes (as the GA's fitness sums over some forty push events) while every
    design meets the same ones; `shared` gives the whole grid one push per interval."""
    run_dir = Path(run_dir)
    preset, task, _ = preset_of(run_dir)
    step = 0.05 if retrain else 0.01
    values = np.round(np.arange(0.20, 0.40 + 1e-9, step), 2)
    designs = np.array([(t, s) for t in values for s in values])
    steps = int(round(episode_s / 0.02))
    if retrain:
        rewards = np.zeros(len(designs))
        for k, d in enumerate(designs):
            env = make_env(preset, task, d[None], seed=seed, envs_per_individual=64, pushes=pushes)
            runner = make_runner(env, load_teacher_cfg(run_dir), log_dir=None)
            torch.manual_seed(seed)
            with open("/dev/null", "w") as devnull:
                runner.learn_quietly(preset.warmup_iterations, devnull)
            rewards[k] = rollout(env, runner.get_inference_policy(), steps).reward.mean()
    else:
        env = make_env(preset, task, designs, seed=seed, envs_per_individual=replicas, pushes=pushes)
        runner = load_teacher(run_dir, env)
        torch.manual_seed(seed)
        st = rollout(env, runner.get_inference_policy(), steps)
        rewards = st.reward.reshape(len(designs), replicas).mean(axis=1)
    grid = rewards.reshape(len(values), len(values))
    i, j, fit = quadratic_optimum(values, grid)
    ri, rj = np.unravel_index(np.argmax(grid), grid.shape)
    ga = None
    best_path = run_dir / "best_design.json"
    if best_path.exists():
        b = json.loads(best_path.read_text())
        ga = (b["thigh_m"], b["shin_m"])
    out = {
        "task": task, "retrain": retrain, "episode_s": episode_s, "replicas": replicas, "pushes": pushes,
        "thigh_m": values.tolist(), "shin_m": values.tolist(), "reward": grid.round(5).tolist(),
        "grid_optimum": {"thigh_m": float(values[i]), "shin_m": float(values[j]),
                         "reward_fit": float(fit[i, j]),
                         "method": "argmax of a least-squares quadratic surface over the grid",
                         "residual_std": float((grid - fit).std())},
        "raw_argmax": {"thigh_m": float(values[ri]), "shin_m": float(values[rj]), "reward": float(grid[ri, rj])},
        "ga_design": None if ga is None else {"thigh_m": ga[0], "shin_m": ga[1]},
    }
    if ga is not None:
        out["ga_vs_grid_m"] = {"thigh": round(abs(ga[0] - values[i]), 3), "shin": round(abs(ga[1] - values[j]), 3)}
    name = "sweep_retrain" if retrain else "sweep"
    (run_dir / f"{name}.json").write_text(json.dumps(out, indent=1))
    from serl_codesign.plots import plot_sweep

    plot_sweep(out, run_dir / f"{name}.png", ga_design=ga)
    return out


def load_teacher_cfg(run_dir: Path) -> dict:
    from serl_codesign.training import load_run_config

    return load_run_config(run_dir)["train_cfg"]
