"""`serl bundle`: the design bundle from a run: design, models, the distilled student as
weights (safetensors, checked against the eager training model through the runtime's own
loader), the teacher checkpoint. Every input file is read and checked before anything is
written."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from rsl_rl.runners import DistillationRunner
from tensordict import TensorDict

from serl_codesign.env import VELOCITY_SCALE
from serl_codesign.runfiles import read_best_design, read_json, read_run_config, student_checkpoint, teacher_checkpoint
from serl_codesign.training import make_env, preset_of
from wow_orin_policy.bundle import student_bytes, student_from_bytes, write_bundle
from wow_orin_policy.networks import ACTION_DIM

PARITY_TOLERANCE = 1e-5


def load_student(run_dir: Path, ck: dict | None = None):
    """The distilled StudentModel of a run (eager, batch 1) and its checkpoint."""
    import contextlib
    import copy
    import os

    ck = ck or student_checkpoint(Path(run_dir) / "distill" / "student.pt")
    preset, task, _ = preset_of(run_dir)
    env = make_env(preset, task, np.array([ck["design"]]), seed=0, envs_per_individual=1)
    with open(os.devnull, "w") as devnull, contextlib.redirect_stdout(devnull):
        runner = DistillationRunner(env, copy.deepcopy(ck["cfg"]), log_dir=None, device="cpu")
    student = runner.alg.get_policy()
    try:
        student.load_state_dict(ck["student_state_dict"])
    except RuntimeError as e:  # missing/unexpected keys or shapes: the cfg does not fit the weights
        raise ValueError(f"{Path(run_dir) / 'distill' / 'student.pt'}: the weights do not fit its cfg "
                         f"({str(e).splitlines()[0][:200]})") from None
    return student.eval(), ck


def runtime_parity(student, deployable, steps: int = 200, seed: int = 0) -> float:
    """Max |runtime - eager| over `steps` recurrent steps of random observations, where
    `runtime` is the network the policy node runs: the safetensors bytes of `deployable`
    loaded into a fresh DeployableStudent built from its layout (GRU state carried over
    the whole sequence, an episode reset in the middle)."""
    layout, data = student_bytes(deployable)
    runtime = student_from_bytes(layout, data)
    runtime.reset()
    student.reset()
    g = torch.Generator().manual_seed(seed)
    worst = 0.0
    with torch.no_grad():
        for k in range(steps):
            if k == steps // 2:
                runtime.reset()
                student.reset()
            o = torch.randn(1, student.obs_dim, generator=g)
            a = student(TensorDict({"policy": o}, batch_size=[1]))
            v = student.velocity_estimate / VELOCITY_SCALE
            out = runtime(o)
            worst = max(worst, float((out[:, :ACTION_DIM] - a).abs().max()),
                        float((out[:, ACTION_DIM:] - v).abs().max()))
    return worst


def make_bundle(run_dir: Path, out: Path) -> dict:
    run_dir = Path(run_dir)
    rc = read_run_config(run_dir)
    best = read_best_design(run_dir)
    teacher_checkpoint(run_dir)  # tensors only: a bundle never ships a teacher.pt that runs code
    metrics_path = run_dir / "distill" / "distill_metrics.json"
    metrics = read_json(metrics_path, "distill metrics") if metrics_path.exists() else None
    student, ck = load_student(run_dir)
    deployable = student.to_deployable(VELOCITY_SCALE)
    parity = runtime_parity(student, deployable)
    if not parity < PARITY_TOLERANCE:
        raise ValueError(f"the runtime student differs from the eager model by {parity:.2e}")
    preset, task, seed = preset_of(run_dir)
    env = make_env(preset, task, np.array([ck["design"]]), seed=0, envs_per_individual=1)
    summary = {"ga_best": best, "distill": metrics}
    c = env.task.commands
    write_bundle(out, ck["design"][0], ck["design"][1], task, seed, deployable, run_dir / "teacher.pt",
                 env.task.action_scale, env.task.action_clip, env.dt, env.cfg.observation, summary,
                 extra={"commands": {"vx": list(c.vx), "vy": list(c.vy), "yaw_rate": list(c.yaw_rate)},
                        "design": {"parity_max_abs_diff": parity, "run": str(run_dir), "preset": rc["preset"]}})
    return {"bundle": str(out), "design": ck["design"], "parity_max_abs_diff": parity}
