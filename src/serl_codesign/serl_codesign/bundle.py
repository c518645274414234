"""`serl bundle`: the design bundle (SPEC §6) from a run: design, models, the distilled
student as TorchScript (checked against the eager model), the teacher checkpoint."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
from rsl_rl.runners import DistillationRunner
from tensordict import TensorDict
from wow_orin_policy.bundle import write_bundle

from serl_codesign.distill import VELOCITY_SCALE
from serl_codesign.training import load_run_config, make_env, preset_of


def load_student(run_dir: Path):
    """The distilled StudentModel of a run (eager, batch 1)."""
    import contextlib
    import copy
    import os

    ck = torch.load(Path(run_dir) / "distill" / "student.pt", weights_only=False)
    preset, task, _ = preset_of(run_dir)
    env = make_env(preset, task, np.array([ck["design"]]), seed=0, envs_per_individual=1)
    with open(os.devnull, "w") as devnull, contextlib.redirect_stdout(devnull):
        runner = DistillationRunner(env, copy.deepcopy(ck["cfg"]), log_dir=None, device="cpu")
    student = runner.alg.get_policy()
    student.load_state_dict(ck["student_state_dict"])
    return student.eval(), ck


def jit_parity(student, deployable, steps: int = 200, seed: int = 0) -> float:
    """Max |scripted - eager| over `steps` recurrent steps of random observations."""
    scripted = torch.jit.script(deployable)
    scripted.reset()
    student.reset()
    g = torch.Generator().manual_seed(seed)
    worst = 0.0
    with torch.no_grad():
        for _ in range(steps):
            o = torch.randn(1, student.obs_dim, generator=g)
            a = student(TensorDict({"policy": o}, batch_size=[1]))
            v = student.velocity_estimate / VELOCITY_SCALE
            out = scripted(o)
            worst = max(worst, float((out[:, :9] - a).abs().max()), float((out[:, 9:] - v).abs().max()))
    return worst


def make_bundle(run_dir: Path, out: Path) -> dict:
    run_dir = Path(run_dir)
    rc = load_run_config(run_dir)
    student, ck = load_student(run_dir)
    deployable = student.to_deployable(VELOCITY_SCALE)
    parity = jit_parity(student, deployable)
    if parity >= 1e-5:
        raise ValueError(f"TorchScript student differs from the eager model by {parity:.2e}")
    preset, task, seed = preset_of(run_dir)
    env = make_env(preset, task, np.array([ck["design"]]), seed=0, envs_per_individual=1)
    best = json.loads((run_dir / "best_design.json").read_text())
    metrics_path = run_dir / "distill" / "distill_metrics.json"
    summary = {"ga_best": best, "distill": json.loads(metrics_path.read_text()) if metrics_path.exists() else None}
    c = env.task.commands
    write_bundle(out, ck["design"][0], ck["design"][1], task, seed, deployable, run_dir / "teacher.pt",
                 env.task.action_scale, env.task.action_clip, env.dt, env.cfg.observation, summary,
                 extra={"commands": {"vx": list(c.vx), "vy": list(c.vy), "yaw_rate": list(c.yaw_rate)},
                        "design": {"jit_max_abs_diff": parity, "run": str(run_dir), "preset": rc["preset"]}})
    return {"bundle": str(out), "design": ck["design"], "jit_max_abs_diff": parity}
