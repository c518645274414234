"""`serl distill`: phase 2. With the design fixed, online distillation (the student acts,
the teacher labels) into the deployable GRU student, with a velocity estimator trained
alongside on the true base velocity. Domain randomisation and pushes stay on."""

from __future__ import annotations

import contextlib
import copy
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import torch
from rsl_rl.algorithms import Distillation
from rsl_rl.runners import DistillationRunner
from torch import nn

from serl_codesign.env import PRIVILEGED_VEL_DIM, SerlEnv
from serl_codesign.outputs import refuse_overlap
from serl_codesign.rollout import rollout_at
from serl_codesign.run_loop import peak_rss_mb
from serl_codesign.runfiles import (
    BUILD_ERRORS,
    RunFileError,
    describe_error,
    student_checkpoint,
    teacher_checkpoint,
)
from serl_codesign.training import (
    design_of,
    learn_with_progress,
    load_run_config,
    make_env,
    preset_of,
)
from wow_orin_runtime.command import held, progress

# Robots of the final student / teacher evaluation, each with its own pushes, per preset, and
# its length: the task's whole episode, except for smoke, whose tests need the evaluation to
# run, not its statistics (6 s: past the 1 s settle and one 5 s push interval).
EVAL_ROBOTS = {"smoke": 16, "cpu": 256, "paper": 256}
EVAL_EPISODE_S = {"smoke": 6.0}
EVAL_SEED = 4242  # re-seeds every random stream of the evaluation (commands, noise, DR, pushes)


class EstimatorDistillation(Distillation):
    """rsl_rl Distillation plus the estimator loss ||v̂ - v||² on the privileged velocity."""

    last_hidden_states: tuple[Any, Any]

    def __init__(self, *args, estimator_coef: float = 1.0, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.estimator_coef = estimator_coef

    def update(self) -> dict[str, float]:
        self.num_updates += 1
        behavior_sum, estimator_sum, loss, cnt = 0.0, 0.0, 0, 0
        for _ in range(self.num_learning_epochs):
            self.student.reset(hidden_state=self.last_hidden_states[0])
            self.teacher.reset(hidden_state=self.last_hidden_states[1])
            self.student.detach_hidden_state()
            for batch in self.storage.generator():
                actions = self.student(batch.observations)
                behavior = self.loss_fn(actions, batch.privileged_actions)
                v_true = batch.observations["privileged"][..., :PRIVILEGED_VEL_DIM]
                estimator = nn.functional.mse_loss(self._raw_student.velocity_estimate, v_true)
                loss = loss + behavior + self.estimator_coef * estimator
                behavior_sum += behavior.item()
                estimator_sum += estimator.item()
                cnt += 1
                if cnt % self.gradient_length == 0:
                    self.optimizer.zero_grad()
                    loss.backward()
                    if self.max_grad_norm:
                        nn.utils.clip_grad_norm_(self.student.parameters(), self.max_grad_norm)
                    self.optimizer.step()
                    self.student.detach_hidden_state()
                    loss = 0
                self.student.reset(batch.dones.view(-1))
                self.teacher.reset(batch.dones.view(-1))
                self.student.detach_hidden_state(batch.dones.view(-1))
        self.last_hidden_states = (self.student.get_hidden_state(), self.teacher.get_hidden_state())
        self.student.detach_hidden_state()
        self.storage.clear()
        return {"behavior": behavior_sum / cnt, "estimator": estimator_sum / cnt}


def distill_cfg(teacher_actor_cfg: dict, steps_per_env: int = 24, estimator_memory: bool = False,
                estimator_history: int = 1) -> dict:
    return {
        "num_steps_per_env": steps_per_env,
        "save_interval": 10**9,
        "obs_groups": {"student": ["policy"], "teacher": ["policy", "privileged"]},
        # 4 epochs x (steps / 12) truncated-BPTT windows = many optimiser steps per rollout.
        "algorithm": {"class_name": "serl_codesign.distill:EstimatorDistillation", "num_learning_epochs": 4,
                      "gradient_length": max(1, steps_per_env // 4), "learning_rate": 1e-3, "max_grad_norm": 1.0,
                      "loss_type": "mse", "estimator_coef": 1.0},
        "student": {"class_name": "serl_codesign.student:StudentModel", "hidden_dims": [128, 64],
                    "activation": "elu", "obs_normalization": False, "rnn_type": "gru", "rnn_hidden_dim": 64,
                    "rnn_num_layers": 1, "estimator_dims": [64, 32], "estimator_memory": estimator_memory,
                    "estimator_history": estimator_history,
                    "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": 0.1,
                                         "std_type": "scalar", "learn_std": False}},
        "teacher": copy.deepcopy(teacher_actor_cfg),
    }


def load_widened(model: nn.Module, state: dict[str, torch.Tensor]) -> None:
    """Load `state` into `model`, where a weight of `model` may take more inputs than the
    saved one (an estimator given the GRU state as well): the new inputs start at zero
    weight, so the loaded student behaves exactly as it did and learns to use them."""
    own = model.state_dict()
    for k, w in state.items():
        t = own.get(k)
        if t is not None and w.dim() == 2 and t.shape[0] == w.shape[0] and t.shape[1] > w.shape[1]:
            state[k] = torch.cat([w, w.new_zeros(w.shape[0], t.shape[1] - w.shape[1])], dim=1)
    try:
        model.load_state_dict(state)
    except RuntimeError as e:  # a student of another layout: one line, not torch's listing
        raise ValueError(f"the student's weights do not fit this layout ({str(e).splitlines()[0][:200]})") from None


def student_runner(env: SerlEnv, student_ck: dict, path: Path) -> DistillationRunner:
    """A DistillationRunner built from a student.pt's own cfg (quietly). A cfg that names only
    this project's classes (runfiles.check_config) can still hold values no network can be
    built from (a word for a width, a negative size, a missing section): one RunFileError
    line naming the file."""
    try:
        with open(os.devnull, "w") as devnull, contextlib.redirect_stdout(devnull):
            return DistillationRunner(env, copy.deepcopy(student_ck["cfg"]), log_dir=None, device="cpu")
    except BUILD_ERRORS as e:
        raise RunFileError(f"{path}: student checkpoint: its cfg does not build a student "
                           f"({describe_error(e)})") from None


def load_teacher_weights(runner, teacher_ck: dict, run_dir: Path) -> None:
    """What `runner.load(teacher.pt)` does, from a checkpoint read with weights_only=True
    (rsl_rl's own runner.load would unpickle the file whole, so it is never called)."""
    try:
        runner.alg.load(teacher_ck, None, True)
    except RuntimeError as e:
        raise ValueError(f"{run_dir / 'teacher.pt'}: the teacher does not fit the run's config "
                         f"({str(e).splitlines()[0][:200]})") from None


def parse_design(run_dir: Path, design: str) -> tuple[float, float]:
    if design == "best":
        b = design_of(run_dir)
        return float(b["thigh_m"]), float(b["shin_m"])
    try:
        t, s = (float(x) for x in design.split(","))
    except ValueError:
        raise ValueError(f"--design must be 'best' or 'THIGH,SHIN' in metres, got {design!r}") from None
    return t, s


class TeacherOnEstimate:
    """The teacher acting on the student's velocity estimate v̂_t instead of the true v_t (the
    rest of its privileged input unchanged): a diagnostic that splits the student's gap into
    what the estimator costs and what the imitation costs."""

    def __init__(self, teacher, student) -> None:
        self.teacher, self.student = teacher, student

    @property
    def velocity_estimate(self) -> torch.Tensor:
        return self.student.velocity_estimate

    def __call__(self, obs):
        self.student(obs)  # steps the student's memory and sets v̂_t
        o = obs.clone()
        o["privileged"][:, :PRIVILEGED_VEL_DIM] = self.student.velocity_estimate
        return self.teacher(o)

    def reset(self, dones=None) -> None:
        self.student.reset(dones)


def student_stats(env: SerlEnv, policy, speed: float, seed: int, steps: int) -> dict:
    """Tracking error and falls at one commanded speed over `steps`; estimator RMSE when available."""
    st = rollout_at(env, policy, (speed, 0.0, 0.0), steps, seed)
    up = ~st.fell
    return {"tracking_error_mps": float(st.vel_error[up].mean()) if up.any() else None,
            "fall_rate": float(st.fell.mean()), "velocity_rmse_mps": st.velocity_rmse}


def eval_stats(preset, task: str, design: tuple[float, float], student, teacher, seed: int,
               eval_seed: int = EVAL_SEED) -> dict:
    """The phase-2 evaluation: EVAL_ROBOTS robots of `design` at 0.5 m/s, each with its own
    pushes; student, teacher, and the teacher on the student's v̂."""
    env = make_env(preset, task, np.array([design]), seed=seed + 1, envs_per_individual=EVAL_ROBOTS[preset.name],
                   pushes="per_robot")
    episode_s = EVAL_EPISODE_S.get(preset.name)
    steps = round(episode_s / env.dt) if episode_s is not None else env.max_episode_length
    policies = {"student": student, "teacher": teacher,
                "teacher_on_student_velocity": TeacherOnEstimate(teacher, student)}
    return {"eval_seed": eval_seed, "eval_steps": steps,
            **{name: student_stats(env, policy, 0.5, eval_seed, steps) for name, policy in policies.items()}}


def refuse_student_overlap(run_dir: Path, out_dir: Path, *students: Path | None) -> None:
    """distill and finetune write OUT/student.pt and OUT/distill_metrics.json: never over a
    file they read (`--init-from RUN/distill/student.pt` with OUT = RUN/distill would replace
    the student being continued)."""
    refuse_overlap("--out", [out_dir / "student.pt", out_dir / "distill_metrics.json"],
                   [run_dir / "run_config.json", run_dir / "best_design.json", run_dir / "teacher.pt", *students])


def save_student(out_dir: Path, checkpoint: dict, metrics: dict) -> None:
    """OUT/student.pt and its distill_metrics.json, both written before a signal ends the command."""
    with held():
        torch.save(checkpoint, out_dir / "student.pt")
        (out_dir / "distill_metrics.json").write_text(json.dumps(metrics, indent=2))


INTERRUPTED_HINT = "nothing saved (the student is written when training and evaluation end)"


def distill(run_dir: Path, design: str = "best", iterations: int | None = None, num_envs: int = 512,
            seed: int = 0, out_dir: Path | None = None, init_from: Path | None = None,
            learning_rate: float | None = None, estimator_memory: bool = False,
            push_interval_s: float | None = None, estimator_history: int = 1, eval_seed: int = EVAL_SEED,
            warm_start: Path | None = None) -> dict:
    """Distil the run's teacher; `init_from` (a previous distill's student.pt) continues
    training that student instead of starting from random weights. `warm_start` takes another
    student's weights (another design, another run's physics) as the initial guess only: the
    student sees no design input, so its gait transfers, and the count starts at 0. `push_interval_s`
    pushes the training robots more often than the task does (more push-recovery labels);
    the evaluation keeps the task's interval."""
    run_dir = Path(run_dir)
    preset, task, _ = preset_of(run_dir)
    # iterations=0 with init_from: only evaluate that student (and the teacher).
    n_it = iterations if iterations is not None else {"smoke": 3, "cpu": 150, "paper": 1500}[preset.name]
    if n_it < 0 or (n_it == 0 and init_from is None):
        raise ValueError(f"--iterations must be > 0, or 0 with --init-from (evaluate only); got {n_it}")
    if init_from is not None and warm_start is not None:
        raise ValueError("give --init-from (continue this design's student) or --warm-start (another's), not both")
    if estimator_history < 1:
        raise ValueError(f"--estimator-history must be >= 1 frame, got {estimator_history}")
    # Every input is read and checked before anything is created or written.
    rc = load_run_config(run_dir)
    t, s = parse_design(run_dir, design)
    teacher_ck = teacher_checkpoint(run_dir)
    start_from = init_from if init_from is not None else warm_start
    prev = student_checkpoint(start_from) if start_from is not None else None
    if init_from is not None and prev is not None and prev["design"] != [t, s]:
        raise ValueError(f"{init_from}: student was distilled for design {prev['design']}, not {[t, s]}")
    out_dir = Path(out_dir or run_dir / "distill")
    refuse_student_overlap(run_dir, out_dir, init_from, warm_start)
    out_dir.mkdir(parents=True, exist_ok=True)
    progress(hint=INTERRUPTED_HINT)
    torch.manual_seed(seed)
    torch.set_num_threads(preset.torch_threads)
    # The design is fixed: each robot draws its own pushes (EnvConfig.pushes).
    env = make_env(preset, task, np.array([[t, s]]), seed=seed, envs_per_individual=num_envs, pushes="per_robot",
                   push_interval_s=push_interval_s)
    if prev is not None:  # a warm start may widen the student's layout, never narrow it
        was = prev["cfg"]["student"]
        estimator_memory = estimator_memory or bool(was.get("estimator_memory", False))
        estimator_history = max(estimator_history, int(was.get("estimator_history", 1)))
    cfg = distill_cfg(rc["train_cfg"]["actor"], preset.steps_per_env, estimator_memory, estimator_history)
    if learning_rate is not None:  # e.g. a lower rate to fine-tune a student given by init_from
        cfg["algorithm"]["learning_rate"] = learning_rate
    with open(os.devnull, "w") as devnull, contextlib.redirect_stdout(devnull):
        runner = DistillationRunner(env, copy.deepcopy(cfg), log_dir=str(out_dir / "tensorboard"), device="cpu")
        load_teacher_weights(runner, teacher_ck, run_dir)
    previous_iterations = 0
    if prev is not None:
        load_widened(runner.alg.get_policy(), dict(prev["student_state_dict"]))
        previous_iterations = int(prev.get("iterations", 0)) if init_from is not None else 0
    wall = learn_with_progress(runner, n_it, out_dir / "rsl_rl.log", "distill")
    progress("in the final evaluation")
    student = runner.alg.get_policy()
    teacher = runner.alg.teacher
    student.eval()
    res = {"design": [t, s], "iterations": previous_iterations + n_it, "wall_time_s": round(wall, 1),
           "env_steps": n_it * num_envs * preset.steps_per_env, "peak_rss_mb": round(peak_rss_mb(), 1),
           **eval_stats(preset, task, (t, s), student, teacher, seed, eval_seed)}
    if warm_start is not None and prev is not None:
        res["warm_start"] = {"design": prev["design"], "iterations": int(prev.get("iterations", 0))}
    save_student(out_dir, {"student_state_dict": student.state_dict(), "cfg": cfg, "design": [t, s],
                           "iterations": previous_iterations + n_it}, res)
    return res
