"""Test helpers for the policy runtime: a bundle with a random student, process start/stop,
hostile model files (a TorchScript student and a pickle that write a file, a YAML alias bomb)."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import torch

from wow_orin_policy.bundle import write_bundle
from wow_orin_policy.networks import ACTION_DIM, DeployableStudent
from wow_orin_policy.observation import OBS_DIM, ObservationConfig

DESIGN = (0.31, 0.36)


def make_student(seed: int = 0) -> DeployableStudent:
    torch.manual_seed(seed)
    return DeployableStudent(OBS_DIM, [32, 16], 32, [32])


def make_bundle(out: Path, seed: int = 0, action_scale: float = 0.1, extra: dict | None = None,
                student: DeployableStudent | None = None) -> Path:
    """A complete bundle around a randomly initialised student (small actions: it stands a while)."""
    out.mkdir(parents=True, exist_ok=True)
    teacher = out.parent / f"teacher_{seed}.pt"
    torch.save({"actor_state_dict": {}, "critic_state_dict": {}, "iter": 0}, teacher)
    return write_bundle(out, *DESIGN, "locomotion", seed, student or make_student(seed), teacher, action_scale, 5.0,
                        0.02, ObservationConfig(), {"best_fitness": 1.0}, extra=extra)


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


class WritesAFile(torch.nn.Module):
    """A TorchScript student whose reset() and forward() write `marker` (torch.save runs
    inside TorchScript): loading it the old way wrote the file during validation."""

    def __init__(self, marker: str) -> None:
        super().__init__()
        self.marker = marker
        self.actions = ACTION_DIM  # an attribute: TorchScript cannot close over a global

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        torch.save(x, self.marker)
        return torch.cat([x[:, :self.actions], x[:, :3]], dim=1)

    @torch.jit.export
    def reset(self) -> None:
        torch.save(torch.zeros(1), self.marker)


class PicklePayload:
    """A pickle that runs a shell command when unpickled."""

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


ALIAS_BOMB = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{chr(98 + i)}: &{chr(98 + i)} [*{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, "
    f"*{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}]\n" for i in range(8)
) + "joint_names: *i\n"
