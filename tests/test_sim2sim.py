"""Sim2sim, issue 5's must-show: the committed bundle walks the demo profile through ROS 2
(sim node and policy node as separate processes, lockstep) without falling, at least 3 m,
tracking error <= 0.2 m/s and within 25 % of the same student in the training env driven by
the same command profile."""

from __future__ import annotations

import dataclasses
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
import torch

ROOT = Path(__file__).resolve().parents[1]
BUNDLE = ROOT / "bundles" / "wow_orin_serl"
DURATION, SPEED, YAW = 20.0, 0.4, 0.3


def training_env_tracking(bundle_dir: Path) -> float:
    """The bundle's TorchScript student in SerlEnv (nominal model: no randomisation, pushes
    or sensor noise, like the sim node), same cmd_vel profile and metric as the demo."""
    from serl_codesign.env import EnvConfig, SerlEnv
    from serl_codesign.tasks import make_task
    from wow_orin_bringup.demo import profile
    from wow_orin_policy.bundle import load_bundle
    from wow_orin_policy.networks import ACTION_DIM
    from wow_orin_sim.config import RandomizationConfig

    b = load_bundle(bundle_dir)
    task = dataclasses.replace(make_task(b.task), push_interval_s=0.0)
    env = SerlEnv(EnvConfig(num_envs=1, n_threads=1, randomization=RandomizationConfig(enabled=False),
                            observation_noise=False), task, np.array([[b.thigh, b.shin]]))
    student = b.student
    student.reset()
    settle = min(1.5, 0.1 * DURATION)
    errs = []
    with torch.no_grad():
        for k in range(int(round(DURATION / env.dt))):
            t = k * env.dt
            vx, yaw = profile(t, DURATION, SPEED, YAW)
            env.fix_command(np.array([vx, 0.0, yaw]))
            obs = env.get_observations()
            env.step(student(obs["policy"])[:, :ACTION_DIM])
            assert not bool(env.terminated[0]), f"the student fell in the training env at t = {t:.2f} s"
            v = env.engine.read().base_lin_vel_body[0]
            if t + env.dt >= settle:
                errs.append(np.hypot(v[0] - vx, v[1]))
    return float(np.mean(errs))


@pytest.mark.skipif(not BUNDLE.is_dir(), reason="no committed bundle at bundles/wow_orin_serl")
def test_demo_walks_the_profile_like_the_training_env(ros_env):
    demo = ROOT / "install" / "bin" / "wow-orin-demo"
    r = subprocess.run([str(demo), "--bundle", str(BUNDLE), "--duration", str(DURATION), "--speed", str(SPEED),
                        "--yaw-rate", str(YAW), "--lockstep", "--json", "--plot", str(ROOT / "install" / "demo.png")],
                       env=ros_env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    report = json.loads(r.stdout.strip().splitlines()[-1])
    reference = training_env_tracking(BUNDLE)
    assert report["falls"] == 0
    # The committed bundle (trained under the A1 torque-speed envelope) walks 4.2 m of
    # this profile (0 falls); the bound leaves room for a bundle that tracks a little worse.
    assert report["distance_m"] >= 3.0
    assert report["tracking_error_mps"] <= 0.2
    assert abs(report["tracking_error_mps"] - reference) <= 0.25 * reference, (report, reference)
