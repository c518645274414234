"""Where the positive-only clip of the reward hides the fall penalty.

SERL's tasks sum the weighted terms and clip the sum at zero (`only_positive_rewards`),
termination penalty included. legged_gym adds the termination penalty after the clip. Under
the clip a fall costs the policy nothing at the step it happens whenever the other terms
already sum below zero. This script rolls a teacher out per command class (with pushes unless --no-pushes,
every robot holding its class's command, common random numbers) and reports, per class:

- `negative_share`: the share of upright control steps whose summed reward is below zero
  (clipped to zero: the policy sees no difference between them);
- `falls_with_penalty_clipped`: of the falls, the share whose falling step's sum of the
  other terms was already below zero, so that the termination penalty vanished in the clip;
- `term_per_s`: each term's mean contribution per second over upright robots.

    python benchmarks/reward_clip.py --run results/deploy/teacher --json
    python benchmarks/reward_clip.py --run RUN --checkpoint RUN/checkpoint.pt --json  # mid-run

A run still training has no teacher.pt: `--checkpoint` reads the actor and critic from its
resumable checkpoint instead.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import torch

import serl_codesign.env as env_module
from serl_codesign.command_classes import COMMAND_CLASSES
from serl_codesign.runfiles import evolve_checkpoint
from serl_codesign.training import load_teacher, make_env, preset_of, robot_of


def _teacher_dir(run: Path, checkpoint: Path | None) -> Path:
    """RUN itself, or a scratch run holding RUN's config and the checkpoint's networks."""
    if checkpoint is None:
        return run
    scratch = Path(tempfile.mkdtemp(prefix="reward_clip_"))
    shutil.copy(run / "run_config.json", scratch / "run_config.json")
    alg = evolve_checkpoint(checkpoint)["alg"]
    torch.save({"actor_state_dict": alg["actor_state_dict"], "critic_state_dict": alg["critic_state_dict"]},
               scratch / "teacher.pt")
    return scratch


class TermRecorder:
    """Wraps the env's compute_rewards: keeps the last step's weighted terms."""

    def __init__(self) -> None:
        self.inner = env_module.compute_rewards
        self.terms: dict[str, np.ndarray] = {}

    def __call__(self, weights, inputs, dt):
        self.terms = self.inner(weights, inputs, dt)
        return self.terms


def measure_class(env, policy, rec: TermRecorder, command, steps: int, seed: int) -> dict:
    env.seed(seed)
    env.fix_command(np.asarray(command, dtype=np.float64))
    env.reset_all()
    obs = env.get_observations()
    n = env.num_envs
    alive = np.ones(n, dtype=bool)
    negative = upright = 0
    clipped_falls = falls = 0
    sums: dict[str, float] = {}
    with torch.inference_mode():
        for _ in range(steps):
            obs, _, _, _ = env.step(policy(obs))
            others = sum(v for k, v in rec.terms.items() if k != "termination")
            fell = alive & env.terminated
            stay = alive & ~env.terminated
            falls += int(fell.sum())
            clipped_falls += int((others[fell] < 0).sum())
            total = others + rec.terms.get("termination", 0.0)
            negative += int((total[stay] < 0).sum())
            upright += int(stay.sum())
            for k, v in rec.terms.items():
                sums[k] = sums.get(k, 0.0) + float(v[stay].sum())
            alive = stay
    seconds = max(upright, 1) * env.dt
    return {"fall_rate": falls / n, "negative_share": negative / max(upright, 1),
            "falls_with_penalty_clipped": clipped_falls / falls if falls else None,
            "term_per_s": {k: round(v / seconds, 4) for k, v in sums.items()}}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", type=Path, required=True)
    ap.add_argument("--checkpoint", type=Path)
    ap.add_argument("--robots", type=int, default=64)
    ap.add_argument("--episode-s", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=12345)
    ap.add_argument("--classes", default="stand,forward_0.5,backward_0.2,left_0.2,right_0.2,turn_left_0.5")
    ap.add_argument("--no-pushes", action="store_true", help="the classes without pushes")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    teacher_dir = _teacher_dir(a.run, a.checkpoint)
    preset, task, _ = preset_of(a.run)
    robot, fixed = robot_of(a.run)
    designs = np.tile(np.asarray(fixed, dtype=np.float64), (a.robots, 1))
    rec = TermRecorder()
    env_module.compute_rewards = rec  # the env module's name: SerlEnv._reward calls it
    env = make_env(preset, task, designs, seed=a.seed, envs_per_individual=1, pushes="per_robot", robot=robot,
                   pushes_on=not a.no_pushes)
    policy = load_teacher(teacher_dir, env).get_inference_policy()
    steps = int(round(a.episode_s / env.dt))
    wanted = a.classes.split(",")
    out = {"run": str(a.run), "checkpoint": str(a.checkpoint) if a.checkpoint else None, "robots": a.robots,
           "episode_s": a.episode_s, "pushes": not a.no_pushes, "only_positive_rewards": env.task.only_positive_rewards,
           "classes": {c.name: measure_class(env, policy, rec, c.command, steps, a.seed)
                       for c in COMMAND_CLASSES if c.name in wanted}}
    print(json.dumps(out, indent=None if a.json else 2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
