"""`serl bundle`: the design bundle from a run: design, models, the distilled student as
weights (safetensors, checked against the eager training model through the runtime's own
loader), the teacher checkpoint. Every input file is read and checked before anything is
written."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict

from serl_codesign.distill import student_runner
from serl_codesign.env import VELOCITY_SCALE
from serl_codesign.outputs import refuse_overlap
from serl_codesign.runfiles import read_json, read_run_config, student_checkpoint, teacher_checkpoint
from serl_codesign.student_gate import check_student
from serl_codesign.training import design_of, make_env, preset_of
from wow_orin_policy.bundle import (
    LEGACY_STUDENT_FILES,
    REQUIRED_FILES,
    student_bytes,
    student_from_bytes,
    write_bundle,
)
from wow_orin_policy.networks import ACTION_DIM
from wow_orin_runtime.command import held

PARITY_TOLERANCE = 1e-5


def load_student(run_dir: Path, ck: dict | None = None):
    """The distilled StudentModel of a run (eager, batch 1) and its checkpoint."""
    path = Path(run_dir) / "distill" / "student.pt"
    ck = ck or student_checkpoint(path)
    preset, task, _ = preset_of(run_dir)
    env = make_env(preset, task, np.array([ck["design"]]), seed=0, envs_per_individual=1)
    student = student_runner(env, ck, path).alg.get_policy()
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


def design_source(student_design: list[float], best: dict, replication: Path | None) -> dict:
    """Where the bundle's design comes from, stated in design.json: a replication's pooled
    answer (it must be the design the student was distilled for), the run's own answer, or a
    design given to `serl distill --design`."""
    t, s = (round(float(v), 2) for v in student_design)
    if replication is not None:
        rep = read_json(Path(replication), "replication summary")
        try:
            pooled = rep["pooled_history_fit"]
            answer = (round(float(pooled["thigh_m"]), 2), round(float(pooled["shin_m"]), 2))
            info = {"source": "replication pooled_history_fit", "task": str(rep["task"]),
                    "seeds": [int(x) for x in rep["seeds"]], "interval": pooled["interval"],
                    "history_fit_answers": rep["answers"]["history_fit"], "spread_m": rep["spread_m"]}
        except (KeyError, TypeError, ValueError):
            raise ValueError(f"{Path(replication).name}: not a replication summary with a pooled_history_fit") from None
        if answer != (t, s):
            raise ValueError(f"the student was distilled for {t:.2f} / {s:.2f} m, but the replication's "
                             f"answer is {answer[0]:.2f} / {answer[1]:.2f} m")
        return info
    if (round(float(best["thigh_m"]), 2), round(float(best["shin_m"]), 2)) == (t, s):
        return {"source": f"the run's own answer ({best.get('answer', 'best_design.json')})"}
    return {"source": "the design given to serl distill --design"}


def bundle_inputs(run_dir: Path, replication: Path | None) -> list[Path | None]:
    """Every file `serl bundle` reads."""
    return [run_dir / "run_config.json", run_dir / "best_design.json", run_dir / "teacher.pt",
            run_dir / "distill" / "distill_metrics.json", run_dir / "distill" / "student.pt", replication]


def make_bundle(run_dir: Path, out: Path, replication: Path | None = None, force: bool = False) -> dict:
    """The bundle from RUN's teacher and RUN/distill/student.pt; `replication` (a
    replication.json) names the pooled answer the student was distilled for. A student whose
    recorded fall rate is past student_gate.MAX_FALL_RATE is refused unless `force`."""
    run_dir, out = Path(run_dir), Path(out)
    # write_bundle replaces these files in `out` and removes a format-1 student there
    refuse_overlap("--out", [out / f for f in (*REQUIRED_FILES, *LEGACY_STUDENT_FILES)],
                   bundle_inputs(run_dir, replication))
    rc = read_run_config(run_dir)
    best = design_of(run_dir)
    teacher_checkpoint(run_dir)  # tensors only: a bundle never ships a teacher.pt that runs code
    metrics_path = run_dir / "distill" / "distill_metrics.json"
    metrics = read_json(metrics_path, "distill metrics") if metrics_path.exists() else None
    student, ck = load_student(run_dir)
    deployable = student.to_deployable(VELOCITY_SCALE)
    parity = runtime_parity(student, deployable)
    if not parity < PARITY_TOLERANCE:
        raise ValueError(f"the runtime student differs from the eager model by {parity:.2e}")
    gate = check_student(metrics, metrics_path, force)
    preset, task, seed = preset_of(run_dir)
    env = make_env(preset, task, np.array([ck["design"]]), seed=0, envs_per_individual=1)
    summary = {"design_source": design_source(ck["design"], best, replication), "ga_best": best, "distill": metrics}
    per_command_path = run_dir / "distill" / "per_command.json"  # serl evaluate --student RUN/distill
    if per_command_path.exists():
        table = read_json(per_command_path, "per-command evaluation")
        if table.get("design") != ck["design"]:
            raise ValueError(f"{per_command_path}: evaluated at design {table.get('design')}, the student is "
                             f"for {ck['design']}: rerun serl evaluate --student")
        summary["student"], summary["teacher"] = table["student"], table["teacher"]
        summary["per_command_evaluation"] = {k: table[k] for k in ("episodes", "episode_s", "seed",
                                                                   "push_max_velocity_mps", "push_interval_s")}
    c = env.task.commands
    with held():  # a signal now waits for the bundle's files to be swapped in whole
        write_bundle(out, ck["design"][0], ck["design"][1], task, seed, deployable, run_dir / "teacher.pt",
                     env.task.action_scale, env.task.action_clip, env.dt, env.cfg.observation, summary,
                     extra={"commands": {"vx": list(c.vx), "vy": list(c.vy), "yaw_rate": list(c.yaw_rate)},
                            "design": {"parity_max_abs_diff": parity, "run": str(run_dir), "preset": rc["preset"],
                                       **gate}})
    return {"bundle": str(out), "design": ck["design"], "parity_max_abs_diff": parity, **gate}
