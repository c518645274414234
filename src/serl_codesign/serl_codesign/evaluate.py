"""`serl evaluate`: the teacher at the best design over fixed seeds (paper Table
"Performance Testing"): velocity tracking error, fall rate over 20 s episodes with pushes,
cost of transport (cot.py: positive joint power over m g |v_xy|, and cot_abs with |tau qd|),
max velocity, Froude, and the per-command table."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from serl_codesign.cot import transport_figures
from serl_codesign.env import SerlEnv
from serl_codesign.per_command import evaluate_classes
from serl_codesign.rollout import G, robot_mass, rollout_at, speed_limit_metrics
from serl_codesign.runfiles import read_best_design, teacher_checkpoint
from serl_codesign.training import backend_of, load_teacher, make_env, preset_of, robot_of

# Commands off the forward axis (vx, vy, yaw rate) at which the locomotion teacher's falls
# are reported too: standing, backwards, sideways, turning, all inside the task's ranges.
OTHER_COMMANDS = {
    "stand": (0.0, 0.0, 0.0), "backward_0.2": (-0.2, 0.0, 0.0), "left_0.2": (0.3, 0.2, 0.0),
    "right_0.2": (0.3, -0.2, 0.0), "turn_left_0.5": (0.3, 0.0, 0.5), "turn_right_0.5": (0.3, 0.0, -0.5),
}


def evaluate(run_dir: Path, speeds: tuple[float, ...] = (0.25, 0.5, 0.75), num_envs: int = 64,
             seed: int = 12345, design: tuple[float, float] | None = None, episode_s: float | None = None,
             episodes: int = 300, backend: str | None = None, device: str = "cpu") -> dict:
    """Each robot meets its own pushes (`per_robot`): 64 robots x 4 pushes per episode, not the
    4 pushes that one stream shared by all of them would give. A task that tracks commands
    also gets the per_command table (per_command.py), `episodes` robots per class, with and
    without pushes; its worst class's fall rate is the headline `worst_class_fall_rate`.
    `backend`: the engine to evaluate on (default: the run's own; a teacher trained on one
    backend evaluates on the other)."""
    run_dir = Path(run_dir)
    preset, task, _ = preset_of(run_dir)
    robot, fixed = robot_of(run_dir)
    best = {} if fixed else read_best_design(run_dir)
    teacher_checkpoint(run_dir)  # checked before the robots are built (load_teacher reads it again)
    design = design or fixed or (best["thigh_m"], best["shin_m"])
    designs = np.tile(np.asarray(design, dtype=np.float64), (num_envs, 1))
    backend = backend or backend_of(run_dir)
    env = make_env(preset, task, designs, seed=seed, envs_per_individual=1, pushes="per_robot", robot=robot,
                   backend=backend, device=device)
    runner = load_teacher(run_dir, env)
    policy = runner.get_inference_policy()
    steps = env.max_episode_length if episode_s is None else int(round(episode_s / env.dt))  # 20 s, pushes every 5 s
    out: dict = {"task": task, "design": list(design), "num_envs": num_envs, "seed": seed, "backend": backend,
                 "device": device, "episode_s": steps * env.dt, "tracking": {}}
    mass = robot_mass(env)
    if task == "max_velocity":
        speeds = (1.0,)  # trained with the constant 'go' command only: nothing to track
    falls, runs = [], []
    for v in speeds:
        st = rollout_at(env, policy, (v, 0.0, 0.0), steps, seed)
        runs.append(st)
        up = ~st.fell
        figures = transport_figures(st, mass)
        out["tracking"][f"{v:.2f}"] = {
            "tracking_error_mps": float(np.mean(st.vel_error[up])) if up.any() else None,
            "mean_vx_mps": float(np.mean(st.mean_vx[up])) if up.any() else None,
            "fall_rate": float(np.mean(st.fell)), "cot": figures["cot"], "cot_abs": figures["cot_abs"],
            "cot_speed_mps": figures["speed_mps"]}
        falls.append(np.mean(st.fell))
    at = out["tracking"].get("0.50", next(iter(out["tracking"].values())))
    out["tracking_error_mps"] = at["tracking_error_mps"] if task != "max_velocity" else None
    out["fall_rate"] = float(np.mean(falls))
    out["cot"], out["cot_abs"] = at["cot"], at["cot_abs"]
    # Maximum flat-ground velocity: the 'go' command of max_velocity, or the fastest tracked
    # command (the rollout above, same seed and command); Froude number v^2 / (g l) with l the
    # leg length (thigh + shin).
    vmax = out["tracking"][f"{max(speeds):.2f}"]["mean_vx_mps"] or 0.0
    out["max_velocity_mps"] = vmax
    if task != "max_velocity":  # off the forward axis, and the task's own random command stream
        other = {name: rollout_at(env, policy, cmd, steps, seed) for name, cmd in OTHER_COMMANDS.items()}
        out["fall_rate_by_command"] = {name: float(np.mean(st.fell)) for name, st in other.items()}
        task_st = rollout_at(env, policy, None, steps, seed)
        out["fall_rate_task_commands"] = float(np.mean(task_st.fell))
        runs += [*other.values(), task_st]
        class_designs = np.tile(np.asarray(design, dtype=np.float64), (episodes, 1))

        def class_env(push: bool) -> SerlEnv:
            return make_env(preset, task, class_designs, seed=seed, envs_per_individual=1, pushes="per_robot",
                            robot=robot, pushes_on=push, backend=backend, device=device)

        out.update(evaluate_classes(class_env, policy, steps, seed))
        out["push_max_velocity_mps"] = env.task.push_max_velocity_mps
        out["push_interval_s"] = env.task.push_interval_s
    out["froude"] = vmax**2 / (G * (design[0] + design[1]))
    out.update(speed_limit_metrics(env, runs))
    for k in ("wall_time_s", "env_steps", "peak_rss_mb"):
        out[k] = best.get(k)
    (run_dir / "metrics.json").write_text(json.dumps(out, indent=2))
    return out


def evaluate_student(run_dir: Path, student_dir: Path, episodes: int = 300, episode_s: float | None = None,
                     seed: int = 12345) -> dict:
    """The per_command table of a distilled student (STUDENT_DIR/student.pt) and of its run's
    teacher at the student's design, with the velocity estimator's RMSE per class: the
    deployable policy judged on every command class it must stand, walk and turn in.
    Writes STUDENT_DIR/per_command.json (`serl bundle` copies it into design.json)."""
    from serl_codesign.bundle import load_student
    from serl_codesign.runfiles import student_checkpoint

    run_dir, student_dir = Path(run_dir), Path(student_dir)
    preset, task, _ = preset_of(run_dir)
    robot, _ = robot_of(run_dir)
    teacher_checkpoint(run_dir)
    ck = student_checkpoint(student_dir / "student.pt")
    student, _ = load_student(run_dir, ck)
    design = tuple(float(x) for x in ck["design"])
    designs = np.tile(np.asarray(design, dtype=np.float64), (episodes, 1))
    envs: dict[bool, SerlEnv] = {}

    def class_env(push: bool) -> SerlEnv:
        if push not in envs:
            envs[push] = make_env(preset, task, designs, seed=seed, envs_per_individual=1, pushes="per_robot",
                                  robot=robot, pushes_on=push)
        return envs[push]

    env = class_env(True)
    steps = env.max_episode_length if episode_s is None else int(round(episode_s / env.dt))
    teacher = load_teacher(run_dir, env).get_inference_policy()
    student_table = evaluate_classes(class_env, student, steps, seed)
    rmse = [e["velocity_rmse_mps"] for e in student_table["per_command"].values() if "velocity_rmse_mps" in e]
    student_table["worst_class_velocity_rmse_mps"] = max(rmse) if rmse else None
    out = {"design": list(design), "episodes": episodes, "episode_s": steps * env.dt, "seed": seed,
           "push_max_velocity_mps": env.task.push_max_velocity_mps, "push_interval_s": env.task.push_interval_s,
           "student": student_table, "teacher": evaluate_classes(class_env, teacher, steps, seed)}
    (student_dir / "per_command.json").write_text(json.dumps(out, indent=2))
    return out
