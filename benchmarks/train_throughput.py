"""SERL teacher training throughput against its own physics bound (issue 15).

Runs N PPO iterations of the real training loop (`make_env` + `make_runner`, the preset's
networks, rollout length, epochs and minibatches, mixed designs from the 0.01 m grid as in
the warm-up) and, in the same process on the same engine and robots, the physics bound:
`BatchedEngine.step` with zero actions (the default pose), `steps_per_env` steps from a
reset at a time. The bound is measured before and after the training iterations and pooled,
so a drift in the machine's load shows in both.

    python benchmarks/train_throughput.py --json [--preset cpu] [--iterations N] [--precision auto]
    python benchmarks/train_throughput.py --json --preset paper --backend warp --device cuda

With `--backend warp` the engine is MuJoCo Warp on `--device` (the learner on the same device);
the JSON then names the GPU (`gpu`) and the Warp version.

env_steps_per_s = robots x steps_per_env / (collection + learning) per iteration, the mean
over the timed iterations (one untimed iteration first: allocations, first-call costs).
ratio = env_steps_per_s / physics_steps_per_s.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import tempfile
import time

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # before torch starts its threads

import numpy as np  # noqa: E402
import torch  # noqa: E402

from serl_codesign.presets import PRECISIONS, get_preset, native_bf16  # noqa: E402
from serl_codesign.training import make_env, make_runner, train_cfg_for  # noqa: E402


def mixed_designs(n: int, seed: int) -> np.ndarray:
    """n designs on the 0.01 m grid of [0.2, 0.4]^2, the warm-up's kind of population."""
    return np.round(np.random.default_rng([seed, 99]).uniform(0.2, 0.4, (n, 2)), 2)


def physics_bound(env, steps: int, blocks: int) -> tuple[int, float]:
    """(robot-steps, seconds) of `blocks` x `steps` zero-action engine steps, each block from
    a reset of every robot (outside the timing), as an episode starts. The Warp engine steps
    without numpy readouts (`advance`, its targets a device tensor), as the env's MDP reads it."""
    eng = env.engine
    targets = eng.default_pose.copy()
    step = getattr(eng, "advance", eng.step)
    if hasattr(eng, "advance"):
        targets = torch.as_tensor(targets, dtype=torch.float32, device=env.device)
    total, wall = 0, 0.0
    for _ in range(blocks):
        eng.reset()
        t0 = time.perf_counter()
        for _ in range(steps):
            step(targets)
        wall += time.perf_counter() - t0
        total += eng.n * steps
    return total, wall


def _device_name(device: str) -> str | None:
    return torch.cuda.get_device_name(0) if device == "cuda" and torch.cuda.is_available() else None


def run(preset_name: str, iterations: int, seed: int, bound_blocks: int, precision: str | None = None,
        backend: str = "mujoco", device: str = "cpu") -> dict:
    preset = get_preset(preset_name)
    if precision is not None:
        preset = dataclasses.replace(preset, precision=precision)
    torch.set_num_threads(preset.torch_threads)
    torch.manual_seed(seed)
    env = make_env(preset, "locomotion", mixed_designs(preset.population_size, seed), seed=seed, backend=backend,
                   device=device)
    steps = preset.steps_per_env
    physics_bound(env, 2, 1)  # warm the thread pool and caches
    b_steps, b_wall = physics_bound(env, steps, bound_blocks)
    env.seed(seed)  # training starts from a clean env, as a warm-up chunk does
    env.reset_all()

    with tempfile.TemporaryDirectory(ignore_cleanup_errors=True) as tmp, open(os.devnull, "w") as devnull:
        # A log dir as `serl evolve` has: the runner then keeps its episode statistics,
        # tensorboard scalars and console report, all part of the real loop's cost.
        runner = make_runner(env, train_cfg_for(preset), log_dir=tmp)
        times: list[tuple[float, float]] = []
        log = runner.logger.log

        def record(**kw) -> None:
            times.append((kw["collect_time"], kw["learn_time"]))
            log(**kw)

        runner.logger.log = record  # the runner reports each iteration's split to its logger
        with contextlib.redirect_stdout(devnull):
            runner.learn(1)
            runner.current_learning_iteration += 1
            times.clear()
            runner.learn(iterations)
        if runner.logger.writer is not None:
            runner.logger.writer.close()

    s2, w2 = physics_bound(env, steps, bound_blocks)
    phys_before, phys_after = b_steps / b_wall, s2 / w2
    b_steps, b_wall = b_steps + s2, b_wall + w2
    collect = float(np.mean([c for c, _ in times]))
    learn = float(np.mean([lt for _, lt in times]))
    env_sps = env.num_envs * steps / (collect + learn)
    phys_sps = b_steps / b_wall
    alg = runner.alg
    return {
        "env_steps_per_s": round(env_sps, 1),
        "physics_steps_per_s": round(phys_sps, 1),
        "ratio": round(env_sps / phys_sps, 4),
        "physics_steps_per_s_before_after": [round(phys_before, 1), round(phys_after, 1)],
        "collection_s_per_iter": round(collect, 4),
        "learning_s_per_iter": round(learn, 4),
        "preset": preset.name,
        "backend": backend,
        "device": device,
        "gpu": _device_name(device),
        "precision": "bf16" if getattr(alg, "use_mixed_precision", False) else "fp32",
        "threads": torch.get_num_threads(),
        "cpu_native_bf16": native_bf16(),
        "engine_threads": env.engine.n_threads,
        "num_envs": env.num_envs,
        "steps_per_env": steps,
        "hidden_dims": list(preset.hidden_dims),
        "iterations": iterations,
        "collection_s_each": [round(c, 3) for c, _ in times],
        "learning_s_each": [round(lt, 3) for _, lt in times],
        "load_avg_1min": round(os.getloadavg()[0], 2),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--json", action="store_true", help="print one JSON object (the only output format)")
    p.add_argument("--preset", default="cpu", choices=("cpu", "paper", "smoke"))
    p.add_argument("--iterations", type=int, default=5, help="timed PPO iterations (after one untimed)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--precision", choices=PRECISIONS, default=None,
                   help="override the preset's precision (default: the preset's, 'auto')")
    p.add_argument("--backend", choices=("mujoco", "warp"), default="mujoco", help="the physics engine")
    p.add_argument("--device", choices=("cpu", "cuda"), default="cpu", help="where the warp backend and learner run")
    p.add_argument("--bound-blocks", type=int, default=2,
                   help="zero-action blocks of steps_per_env steps, before and after training each")
    a = p.parse_args(argv)
    if a.iterations < 1 or a.bound_blocks < 1:
        p.error("--iterations and --bound-blocks must be >= 1")
    print(json.dumps(run(a.preset, a.iterations, a.seed, a.bound_blocks, a.precision, a.backend, a.device)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
