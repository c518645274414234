"""Test helpers for the policy runtime: a bundle with a random student, process start/stop."""

from __future__ import annotations

import subprocess
from pathlib import Path

import torch
from wow_orin_policy.bundle import write_bundle
from wow_orin_policy.networks import DeployableStudent
from wow_orin_policy.observation import OBS_DIM, ObservationConfig

DESIGN = (0.31, 0.36)


def make_student(seed: int = 0) -> DeployableStudent:
    torch.manual_seed(seed)
    return DeployableStudent(OBS_DIM, [32, 16], 32, [32])


def make_bundle(out: Path, seed: int = 0, action_scale: float = 0.1, extra: dict | None = None) -> Path:
    """A complete bundle around a randomly initialised student (small actions: it stands a while)."""
    out.mkdir(parents=True, exist_ok=True)
    teacher = out.parent / f"teacher_{seed}.pt"
    torch.save({"model_state_dict": {}, "iter": 0}, teacher)
    return write_bundle(out, *DESIGN, "locomotion", seed, make_student(seed), teacher, action_scale, 5.0, 0.02,
                        ObservationConfig(), {"best_fitness": 1.0}, extra=extra)


def start(exe: str, env: dict[str, str], *params: str) -> subprocess.Popen:
    args = [exe, "--ros-args"]
    for p in params:
        args += ["-p", p]
    return subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def stop(proc: subprocess.Popen) -> str:
    """SIGINT, then SIGKILL; the process's output."""
    if proc.poll() is None:
        proc.send_signal(2)
    try:
        out, _ = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out or ""
