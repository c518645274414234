"""Fingerprints of everything a refactor must keep byte for byte, printed as JSON: run it at
two commits (`source scripts/env.sh` first) and compare the outputs; equal JSON means equal
models and rollouts.

- the MJCF text and the compiled model (masses, inertias, ranges, gains, damping, one step's
  state) of 3 Wow Orin designs x 2 knee couplings, and the MJCF of each comparison robot;
- a randomised, pushed engine rollout of 50 steps for every robot;
- 80 env steps (observations, rewards, dones, episode logs) of every task on every robot.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from typing import Any

import mujoco
import numpy as np
import torch

from serl_codesign.env import EnvConfig, SerlEnv
from serl_codesign.tasks import TASKS, make_task
from serl_codesign.train import robot_design
from wow_orin_description import registry
from wow_orin_description.mjcf import ModelOptions
from wow_orin_sim.config import EngineConfig, PushConfig, RandomizationConfig
from wow_orin_sim.engine import BatchedEngine, Readouts

DESIGNS = [(0.2, 0.2), (0.3, 0.3), (0.4, 0.37)]
COUPLINGS = ("parallel", "mirror")


def digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


def model_hashes() -> dict[str, str]:
    out = {}
    wow = registry.load_robot(registry.DEFAULT)
    for coupling in COUPLINGS:
        for thigh, shin in DESIGNS:
            xml = registry.build_model(wow, thigh, shin, ModelOptions(coupling=coupling))
            m = mujoco.MjModel.from_xml_string(xml)
            d = mujoco.MjData(m)
            mujoco.mj_step(m, d)
            key = f"{coupling}_{thigh}_{shin}"
            out[f"mjcf_{key}"] = digest(xml.encode())
            out[f"compiled_{key}"] = digest(np.concatenate([
                m.body_mass, m.body_inertia.ravel(), m.jnt_range.ravel(), m.actuator_gainprm.ravel(),
                m.dof_damping, d.qpos, d.qvel, d.sensordata]).tobytes())
    for name in registry.ROBOTS:
        if name != registry.DEFAULT:
            xml = registry.build_model(registry.load_robot(name), *robot_design(name))
            out[f"mjcf_{name}"] = digest(xml.encode())
    return out


def _designs(robot: str, extra: list[tuple[float, float]], copies: int) -> np.ndarray:
    """Wow Orin's test designs (and `extra`), or `copies` of another robot's own design."""
    if robot == registry.DEFAULT:
        return np.array(DESIGNS + extra)
    return np.array([robot_design(robot)] * copies)


def _readouts(r: Readouts) -> str:
    return digest(b"".join(np.ascontiguousarray(getattr(r, f.name)).tobytes() for f in dataclasses.fields(r)))


def engine_hashes() -> dict[str, str]:
    out = {}
    for name in registry.ROBOTS:
        cfg = EngineConfig(n_threads=1, randomization=RandomizationConfig(enabled=True),
                           push=PushConfig(interval_s=0.2))
        engine = BatchedEngine(_designs(name, [], 3), cfg, seed=3, robot=registry.load_robot(name))
        rng = np.random.default_rng(0)
        engine.randomize()
        engine.reset()
        steps = [_readouts(engine.step(engine.default_pose + 0.2 * rng.standard_normal(engine.default_pose.shape)))
                 for _ in range(50)]
        out[f"engine_{name}"] = digest("".join(steps).encode())
    return out


def _extras(extras: dict[str, Any]) -> bytes:
    """The step's extras: time-out flags and the episode's reward sums and fall rate."""
    flat = {k: v.numpy().tolist() if hasattr(v, "numpy") else
            {kk: vv for kk, vv in v.items() if kk.startswith("rew_") or kk == "fall_rate"}
            for k, v in extras.items()}
    return json.dumps(flat, sort_keys=True, default=str).encode()


def env_hashes() -> dict[str, str]:
    out = {}
    for task in sorted(TASKS):
        for robot in registry.ROBOTS:
            designs = _designs(robot, [(0.35, 0.25)], 2)
            env = SerlEnv(EnvConfig(num_envs=2 * len(designs), envs_per_individual=2, n_threads=1, robot=robot),
                          make_task(task), designs, seed=5)
            torch.manual_seed(0)
            steps = [digest(b"".join(v.numpy().tobytes() for v in env.get_observations().values()))]
            for _ in range(80):
                obs, rew, done, extras = env.step(torch.randn(env.num_envs, env.num_actions) * 0.5)
                steps.append(digest(b"".join(v.numpy().tobytes() for v in obs.values()) + rew.numpy().tobytes()
                                    + done.numpy().tobytes() + _extras(extras)))
            out[f"env_{task}_{robot}"] = digest("".join(steps).encode())
    return out


if __name__ == "__main__":
    print(json.dumps(model_hashes() | engine_hashes() | env_hashes(), indent=0))
