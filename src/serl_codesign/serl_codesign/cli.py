"""`serl`: the SERL co-design command line (evolve, sweep, evaluate, distill, finetune, replicate, bundle; train
and compare: one fixed robot and the robots' comparison)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import re
import sys
from pathlib import Path
from typing import Any

from wow_orin_runtime.argtypes import ArgumentParser, number, short
from wow_orin_runtime.paths import output_dir, output_file

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # before torch starts its threads

# Every numeric option: finite and in range, else one line and exit 2 before any work (and
# before anything in RUN is overwritten). NaN passes a plain `< 1` check; 0 replicas used to
# fall back to the preset's full size.
SEED = number(int, 0, 2**31 - 1)
ITERATIONS = number(int, 0, 1_000_000)
LEARNING_RATE = number(float, 0, 1, lo_open=True)
HORIZON_S = number(float, 0.02, 3600)  # at least one control period


def _name(text: str) -> str:
    """An output file stem inside RUN: no path separators, no `..`."""
    if not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,63}", text) or ".." in text:
        raise argparse.ArgumentTypeError(f"must be a file name stem (letters, digits, _ . -), "
                                         f"got {short(text)}")
    return text


def _design(text: str) -> str:
    """'best' or THIGH,SHIN with two finite numbers (the range is checked by distill)."""
    parts = text.split(",")
    try:
        ok = text == "best" or (len(parts) == 2 and all(math.isfinite(float(x)) for x in parts))
    except ValueError:
        ok = False
    if not ok:
        raise argparse.ArgumentTypeError(f"must be 'best' or THIGH,SHIN in metres, got {short(text)}")
    return text


def _evolve(a: argparse.Namespace) -> int:
    from serl_codesign.evolve import evolve
    from serl_codesign.presets import get_preset

    if a.seeds is not None:  # one Ray job per seed, OUT/seed<k>/
        if a.backend != "mujoco":
            raise ValueError("--seeds runs the mujoco backend only; start one --seed run per seed for --backend warp")
        from serl_codesign.jobs import read_result, run_jobs
        from serl_codesign.replication import evolve_jobs

        jobs = evolve_jobs(a.task, a.preset, a.seeds, Path(a.out), a.evolutions, a.pushes, a.cpus_per_job)
        run_jobs(jobs, address=a.ray_address)
        print(json.dumps({j.name: read_result(j)["history_fit"] for j in jobs}))
        return 0
    preset = get_preset(a.preset)
    if a.evolutions is not None:
        preset = dataclasses.replace(preset, num_evolutions=a.evolutions)
    best = evolve(a.task, preset, a.seed, Path(a.out), resume=a.resume, pushes=a.pushes, backend=a.backend,
                  device=a.device)
    print(json.dumps(best))
    return 0


def _train(a: argparse.Namespace) -> int:
    from serl_codesign.presets import get_preset
    from serl_codesign.train import robot_design, train

    if a.robot != "wow_orin" and (a.thigh is not None or a.shin is not None):
        raise ValueError(f"--thigh/--shin are for wow_orin only: {a.robot} has one design")
    design = robot_design(a.robot, a.thigh, a.shin)
    print(json.dumps(train(a.robot, a.task, get_preset(a.preset), a.seed, Path(a.out), design=design,
                           pushes=a.pushes, resume=a.resume, iterations=a.iterations, draws=a.draws,
                           eval_every=a.eval_every, eval_episodes=a.eval_episodes, eval_episode_s=a.eval_episode_s,
                           backend=a.backend, device=a.device, warm_start=a.warm_start)))
    return 0


def _compare(a: argparse.Namespace) -> int:
    from serl_codesign.compare import compare

    result = compare([Path(r) for r in a.runs], Path(a.out), num_envs=a.num_envs, seed=a.seed,
                     episode_s=a.episode_s, settle_s=a.settle_s)
    print(json.dumps({e["robot"]: {k: e[k] for k in ("cot", "cot_at_froude", "max_velocity_mps", "froude")}
                      for e in result["robots"]}))
    return 0


def _seeds(text: str) -> list[int]:
    """Comma-separated distinct seeds."""
    try:
        seeds = [int(SEED(x)) for x in text.split(",")]
    except argparse.ArgumentTypeError:
        seeds = []
    if not seeds or len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"must be distinct comma-separated seeds, got {short(text)}")
    return seeds


def _sweep(a: argparse.Namespace) -> int:
    if a.retrain:  # one Ray job per design: a fresh policy on it alone
        from serl_codesign.retrain_sweep import retrain_sweep

        out = retrain_sweep(Path(a.run), grid_step=a.grid, iterations=a.iterations, envs=a.envs,
                            episode_s=a.episode_s, address=a.ray_address, cpus_per_job=a.cpus_per_job,
                            out=Path(a.out) if a.out else None)
        print(json.dumps({k: out.get(k) for k in ("spearman", "spearman_interval", "budget_env_steps")}))
        return 0
    if a.critic:
        from serl_codesign.sweep import critic_map

        out = critic_map(Path(a.run), replicas=a.replicas)
        print(json.dumps({k: out[k] for k in ("grid_optimum", "spearman_vs_fitness", "horizon_s")}))
        return 0
    from serl_codesign.sweep import sweep

    print(json.dumps(sweep(Path(a.run), replicas=a.replicas, pushes=a.pushes,
                           episode_s=a.episode_s, accounting=a.accounting, name=a.name)["grid_optimum"]))
    return 0


def _evaluate(a: argparse.Namespace) -> int:
    from serl_codesign.evaluate import evaluate

    if a.student:
        from serl_codesign.evaluate import evaluate_student

        out = evaluate_student(Path(a.run), Path(a.student), episodes=a.episodes, episode_s=a.episode_s)
        print(json.dumps({who: {k: out[who][k] for k in ("worst_class_fall_rate", "worst_class")}
                          for who in ("student", "teacher")}))
        return 0
    print(json.dumps(evaluate(Path(a.run), num_envs=a.num_envs, episode_s=a.episode_s, episodes=a.episodes,
                              backend=a.backend, device=a.device)))
    return 0


def _distill(a: argparse.Namespace) -> int:
    from serl_codesign.distill import distill

    init = Path(a.init_from) if a.init_from else None
    warm = Path(a.warm_start) if a.warm_start else None
    out = Path(a.out) if a.out else None
    print(json.dumps(distill(Path(a.run), a.design, a.iterations, out_dir=out, init_from=init, warm_start=warm,
                             learning_rate=a.learning_rate, estimator_memory=a.estimator_memory,
                             push_interval_s=a.push_interval, estimator_history=a.estimator_history,
                             eval_seed=a.eval_seed)))
    return 0


def _finetune(a: argparse.Namespace) -> int:
    from serl_codesign.finetune import finetune

    print(json.dumps(finetune(Path(a.run), Path(a.init_from), a.iterations, Path(a.out),
                              learning_rate=a.learning_rate)))
    return 0


def _replicate(a: argparse.Namespace) -> int:
    from serl_codesign.replication import replicate

    summary = replicate(a.task, a.preset, a.seeds, Path(a.out), address=a.ray_address, cpus_per_job=a.cpus_per_job)
    print(json.dumps(summary["spread_m"]))
    return 0


def _validate(a: argparse.Namespace) -> int:
    from serl_codesign.validation import validate

    result = validate(Path(a.out), [Path(r) for r in a.teachers], seeds=a.seeds, preset_name=a.preset)
    print(json.dumps({k: result[k] for k in ("verdict", "seed_std", "spearman")}))
    return 0


def _bundle(a: argparse.Namespace) -> int:
    from serl_codesign.bundle import make_bundle

    print(json.dumps(make_bundle(Path(a.run), Path(a.out), Path(a.replication) if a.replication else None,
                                 force=a.force)))
    return 0


def _ray_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--ray-address", default=None,
                   help="a Ray cluster (ray start --head); default: a local Ray on this machine's cores")
    p.add_argument("--cpus-per-job", type=number(float, 0.1, 256), default=1.0,
                   help="CPUs Ray reserves for each job (torch threads follow)")


def _backend_options(p: argparse.ArgumentParser, run_default: bool = False) -> None:
    """--backend and --device (wow_orin_sim.config; docs/gpu.md says which to pick)."""
    from wow_orin_sim.config import BACKENDS, DEVICES

    p.add_argument("--backend", choices=BACKENDS, default=None if run_default else "mujoco",
                   help="physics engine: mujoco (C MuJoCo on CPU threads) or warp (MuJoCo Warp)"
                        + ("; default: the run's own" if run_default else "; part of the run: --resume keeps it"))
    p.add_argument("--device", choices=DEVICES, default="cpu", help="where the warp backend runs")


Subparsers = argparse._SubParsersAction  # what add_subparsers returns


def _evolve_parser(sub: Subparsers, tasks: tuple[str, ...], presets: tuple[str, ...]) -> None:
    e = sub.add_parser("evolve", help="structure evolution with a morphology-conditioned teacher")
    e.add_argument("--task", choices=tasks, default="locomotion", help="what the robots learn")
    e.add_argument("--preset", choices=presets, default="cpu", help="population, robots and PPO budget")
    e.add_argument("--seed", type=SEED, default=0, help="seed of the GA, PPO and every random stream")
    e.add_argument("--seeds", type=_seeds, default=None,
                   help="several seeds, one Ray job each, into OUT/seed<k>/ (instead of --seed)")
    e.add_argument("--out", type=output_dir, required=True,
                   help="run directory (history, teacher, best_design.json)")
    e.add_argument("--resume", action="store_true", help="continue from DIR/checkpoint.pt")
    e.add_argument("--pushes", choices=("shared", "per_replica"), default="shared",
                   help="shared: one push stream for every robot; per_replica: replica k of every "
                        "individual gets push k (both fair between individuals)")
    e.add_argument("--evolutions", type=number(int, 1, 10_000), default=None,
                   help="override the preset's number of evolution iterations")
    _backend_options(e)
    _ray_options(e)
    e.set_defaults(func=_evolve)


def _sweep_parser(sub: Subparsers, tasks: tuple[str, ...], presets: tuple[str, ...]) -> None:
    s = sub.add_parser("sweep", help="teacher reward over the whole design grid")
    s.add_argument("--run", required=True, help="a finished `serl evolve` run directory")
    s.add_argument("--retrain", action="store_true",
                   help="a fresh policy trained on each design alone (one Ray job per design, coarse grid)")
    s.add_argument("--critic", action="store_true",
                   help="the teacher's critic value of the start states per design instead (RUN/sweep_critic.json)")
    s.add_argument("--grid", type=number(float, 0.01, 0.2), default=0.05, help="--retrain: grid step, m")
    s.add_argument("--iterations", type=number(int, 1, 100_000), default=None,
                   help="--retrain: PPO iterations per design (default: the preset's warm-up iterations)")
    s.add_argument("--envs", type=number(int, 1, 4096), default=64, help="--retrain: robots per design")
    s.add_argument("--out", type=output_file, default=None,
                   help="--retrain: also write the comparison here (default RUN/retrain.json)")
    _ray_options(s)
    s.add_argument("--replicas", type=number(int, 1, 4096), default=16,
                   help="robots (episodes) per design cell; more = less noise on a flat surface")
    s.add_argument("--pushes", choices=("per_replica", "shared"), default="per_replica",
                   help="per_replica: replica k of every design gets push k; shared: one push for the grid")
    s.add_argument("--accounting", choices=("fitness", "episode"), default="fitness",
                   help="headline reward: fitness = summed over the horizon through falls and resets, as "
                        "the GA's fitness; episode = the return until the first fall (both are written)")
    s.add_argument("--episode-s", type=HORIZON_S, default=10.0, help="horizon of the rollout, seconds")
    s.add_argument("--name", type=_name, default=None, help="output name in RUN (default sweep, or sweep_retrain)")
    s.set_defaults(func=_sweep)


def _evaluate_parser(sub: Subparsers, tasks: tuple[str, ...], presets: tuple[str, ...]) -> None:
    v = sub.add_parser("evaluate", help="tracking error, falls and COT of the teacher at the best design")
    v.add_argument("--run", required=True, help="a finished `serl evolve` run directory")
    v.add_argument("--num-envs", type=number(int, 1, 65536), default=64,
                   help="robots per command, each with its own pushes")
    v.add_argument("--episode-s", type=HORIZON_S, default=None, help="episode length (default: the task's, 20 s)")
    v.add_argument("--episodes", type=number(int, 1, 65536), default=300,
                   help="robots (episodes) per command class of the per_command table, each with and without pushes")
    v.add_argument("--student", default=None,
                   help="a distill/finetune folder: the per_command table of its student.pt and of the teacher "
                        "at its design, with the estimator's RMSE per class (FOLDER/per_command.json)")
    _backend_options(v, run_default=True)
    v.set_defaults(func=_evaluate)


def _distill_parser(sub: Subparsers, tasks: tuple[str, ...], presets: tuple[str, ...]) -> None:
    d = sub.add_parser("distill", help="phase 2: distil the teacher into the deployable GRU student")
    d.add_argument("--run", required=True, help="a finished `serl evolve` run directory")
    d.add_argument("--design", type=_design, default="best", help="'best' or THIGH,SHIN")
    d.add_argument("--iterations", type=ITERATIONS, default=None, help="0 with --init-from: evaluate that student only")
    d.add_argument("--out", type=output_dir, default=None, help="output folder (default RUN/distill)")
    d.add_argument("--init-from", help="continue training this student.pt (from an earlier distill)")
    d.add_argument("--warm-start", help="start from this student.pt's weights though it was distilled for "
                                        "another design or run (an initial guess; iterations count from 0)")
    d.add_argument("--learning-rate", type=LEARNING_RATE, default=None, help="override the distillation learning rate")
    d.add_argument("--estimator-memory", action="store_true",
                   help="the velocity estimator also sees the GRU's previous state (implied by an "
                        "--init-from student that has it)")
    d.add_argument("--estimator-history", type=number(int, 1, 64), default=1,
                   help="frames the velocity estimator sees: o_t and the K-1 before it (default 1; "
                        "with --init-from, at least the given student's)")
    d.add_argument("--eval-seed", type=SEED, default=4242,
                   help="seed of the final evaluation's random streams (another seed: another 256 robots)")
    d.add_argument("--push-interval", type=number(float, 0, 3600), default=None,
                   help="seconds between pushes while training (default: the task's); evaluation keeps the task's")
    d.set_defaults(func=_distill)


def _finetune_parser(sub: Subparsers, tasks: tuple[str, ...], presets: tuple[str, ...]) -> None:
    f = sub.add_parser("finetune", help="PPO on a distilled student's action head (estimator and GRU frozen)")
    f.add_argument("--run", required=True, help="the run whose teacher gives the critic")
    f.add_argument("--init-from", required=True, help="the distilled student.pt to fine-tune")
    f.add_argument("--iterations", type=number(int, 1, 1_000_000), default=150,
                   help="PPO iterations on the student's head")
    f.add_argument("--out", type=output_dir, required=True, help="output folder (student.pt, distill_metrics.json)")
    f.add_argument("--learning-rate", type=LEARNING_RATE, default=1e-4, help="Adam learning rate")
    f.set_defaults(func=_finetune)


def _replicate_parser(sub: Subparsers, tasks: tuple[str, ...], presets: tuple[str, ...]) -> None:
    r = sub.add_parser("replicate", help="evolve + sweep + evaluate over several seeds; OUT/replication.json")
    r.add_argument("--task", choices=tasks, default="locomotion", help="what the robots learn")
    r.add_argument("--preset", choices=presets, default="cpu", help="population, robots and PPO budget")
    r.add_argument("--seeds", type=_seeds, default="0,1,2", help="comma-separated seeds")
    r.add_argument("--out", type=output_dir, required=True,
                   help="OUT/seed<k>/ per run; a rerun skips finished steps")
    _ray_options(r)
    r.set_defaults(func=_replicate)


def _train_parser(sub: Subparsers, tasks: tuple[str, ...], presets: tuple[str, ...]) -> None:
    from wow_orin_description.registry import ROBOTS

    t = sub.add_parser("train", help="PPO on one fixed robot (no GA) with the SERL run's settings")
    t.add_argument("--robot", choices=ROBOTS, default="wow_orin", help="which robot")
    t.add_argument("--task", choices=tasks, default="locomotion", help="what the robot learns")
    t.add_argument("--preset", choices=presets, default="cpu", help="robots and PPO budget (as serl evolve)")
    t.add_argument("--seed", type=SEED, default=0, help="seed of PPO and every random stream")
    t.add_argument("--out", type=output_dir, required=True,
                   help="run directory (run_config, history, teacher.pt, train.json)")
    t.add_argument("--thigh", type=number(float, 0.0, 10.0), default=None,
                   help="wow_orin: thigh length, m (default: the table's nominal)")
    t.add_argument("--shin", type=number(float, 0.0, 10.0), default=None,
                   help="wow_orin: shin length, m (default: the table's nominal)")
    t.add_argument("--pushes", choices=("shared", "per_replica"), default="per_replica",
                   help="as serl evolve --pushes (the committed SERL runs: per_replica)")
    t.add_argument("--resume", action="store_true", help="continue from DIR/checkpoint.pt")
    t.add_argument("--iterations", type=number(int, 1, 10_000_000), default=None,
                   help="PPO iterations in all, whole chunks (default: a SERL run's, warm-up + evolutions); "
                        "a finished run given more continues with --resume")
    t.add_argument("--draws", choices=("fair", "per_robot"), default="fair",
                   help="fair: SERL's rule (replica k of every individual shares commands, pushes, randomisation); "
                        "per_robot: each robot its own draws (a deployment teacher; overrides --pushes)")
    t.add_argument("--eval-every", type=number(int, 0, 1_000_000), default=0,
                   help="chunks between learning-curve points (learning_curve.csv/png: falls per command class "
                        "with pushes); 0: none")
    t.add_argument("--eval-episodes", type=number(int, 1, 65536), default=128,
                   help="robots per command class at each learning-curve point")
    t.add_argument("--eval-episode-s", type=HORIZON_S, default=10.0, help="episode length of a learning-curve point")
    t.add_argument("--warm-start", type=Path, default=None, metavar="CHECKPOINT",
                   help="start from the actor and critic of another run's checkpoint.pt (same network; "
                        "optimizer and counts start fresh); recorded in run_config.json, give it again with --resume")
    _backend_options(t)
    t.set_defaults(func=_train)


def _compare_parser(sub: Subparsers, tasks: tuple[str, ...], presets: tuple[str, ...]) -> None:
    c = sub.add_parser("compare", help="evaluate serl train runs of the robots side by side (comparison.json)")
    c.add_argument("--runs", nargs="+", required=True,
                   help="serl train run directories: a locomotion and a max_velocity run per robot")
    c.add_argument("--out", type=output_dir, required=True, help="output folder (comparison.json, comparison.png)")
    c.add_argument("--num-envs", type=number(int, 1, 65536), default=64, help="robots per rollout, each its own pushes")
    c.add_argument("--seed", type=SEED, default=12345, help="seed of every rollout's random streams")
    c.add_argument("--episode-s", type=HORIZON_S, default=None, help="episode length (default: the task's, 20 s)")
    c.add_argument("--settle-s", type=number(float, 0, 3600), default=1.0,
                   help="seconds at the start of each episode left out of the speed and power averages")
    c.set_defaults(func=_compare)


def _validate_parser(sub: Subparsers, tasks: tuple[str, ...], presets: tuple[str, ...]) -> None:
    va = sub.add_parser("validate", help="the shared teachers' landscape against designs trained from scratch "
                                         "(results/validation; docs/serl.md, the independent check)")
    va.add_argument("--out", required=True, help="folder: DESIGN/seed<k>/ per run, validation.json/png")
    va.add_argument("--teachers", nargs="+", required=True,
                    help="the shared-teacher runs whose sweep.json surfaces are checked")
    va.add_argument("--seeds", type=_seeds, default="0,1", help="training seeds per design")
    va.add_argument("--preset", choices=presets, default="cpu", help="serl train's budget per run")
    va.set_defaults(func=_validate)


def _bundle_parser(sub: Subparsers, tasks: tuple[str, ...], presets: tuple[str, ...]) -> None:
    from serl_codesign.student_gate import MAX_FALL_RATE

    b = sub.add_parser("bundle", help="write the design bundle (docs/bundle.md) for the runtime nodes")
    b.add_argument("--run", required=True, help="the run (its distilled/fine-tuned student and design)")
    b.add_argument("--out", type=output_dir, required=True,
                   help="bundle directory to write (never one holding the run's own files)")
    b.add_argument("--replication", default=None,
                   help="a replication.json whose pooled answer the student was distilled for "
                        "(recorded in design.json)")
    b.add_argument("--force", action="store_true",
                   help=f"bundle a student whose recorded fall rate is above {MAX_FALL_RATE:.0%}% of its "
                        f"evaluation episodes, or not recorded (design.json says it was forced)")
    b.set_defaults(func=_bundle)


SUBCOMMANDS = (_evolve_parser, _sweep_parser, _evaluate_parser, _distill_parser, _finetune_parser,
               _replicate_parser, _train_parser, _compare_parser, _validate_parser, _bundle_parser)


class _SubcommandParser(ArgumentParser):
    """A subcommand's parser: its help shows every option's default."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**{"formatter_class": argparse.ArgumentDefaultsHelpFormatter, **kwargs})


def build_parser() -> argparse.ArgumentParser:
    """Every subcommand and option (one builder per subcommand), each with help text and its
    default shown."""
    from serl_codesign.presets import PRESETS
    from serl_codesign.tasks import TASKS

    p = ArgumentParser(prog="serl", description=__doc__)
    sub = p.add_subparsers(dest="cmd", required=True, metavar="COMMAND", parser_class=_SubcommandParser)
    for add in SUBCOMMANDS:
        add(sub, tuple(TASKS), tuple(PRESETS))
    return p


def _os_error(err: OSError) -> str:
    """An OSError as one line: what failed, on which path (cut short), and why."""
    where = f"{short(str(err.filename))[1:-1]}: " if err.filename else ""
    return f"{where}{err.strerror or type(err).__name__}"


def main(argv: list[str] | None = None) -> int:
    a = build_parser().parse_args(argv)
    from wow_orin_runtime.command import progress

    progress(prog=f"serl {a.cmd}")
    try:
        return a.func(a)
    except (FileNotFoundError, ValueError) as err:  # FileNotFoundError: a run file's own message
        print(f"serl {a.cmd}: error: {err}", file=sys.stderr)
        return 2
    except OSError as err:  # a path the file system refuses (too long, read-only, full disk)
        print(f"serl {a.cmd}: error: {_os_error(err)}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
