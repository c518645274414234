"""The deployment teacher's run: `serl distill`, `serl finetune` and `serl bundle` take a
`serl train` run (a fixed design, no best_design.json; with one design every robot draws its
own commands, as the deployment teacher's did); its tracking kernel is part of
its identity, and a run may start from another's weights (a warm start)."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from serl_codesign.bundle import make_bundle
from serl_codesign.distill import distill
from serl_codesign.finetune import finetune
from serl_codesign.presets import get_preset
from serl_codesign.runfiles import RunFileError, evolve_checkpoint
from serl_codesign.train import load_weights, train
from serl_codesign.training import design_of, make_env, make_runner, train_cfg_for

TINY = dataclasses.replace(get_preset("smoke"), warmup_iterations=2, num_evolutions=0)
DESIGN = (0.33, 0.34)


@pytest.fixture(scope="module")
def deploy_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("deploy") / "teacher"
    train("wow_orin", "locomotion_deploy", TINY, 0, out, design=DESIGN, draws="per_robot")
    return out


def test_a_train_run_answers_its_fixed_design(deploy_run: Path) -> None:
    assert not (deploy_run / "best_design.json").exists()
    best = design_of(deploy_run)
    assert (best["thigh_m"], best["shin_m"]) == DESIGN


def test_distill_finetune_and_bundle_a_train_run(deploy_run: Path, tmp_path: Path) -> None:
    res = distill(deploy_run, iterations=1, num_envs=16, out_dir=deploy_run / "distill")
    assert res["design"] == list(DESIGN) and res["iterations"] == 1
    tuned = finetune(deploy_run, deploy_run / "distill" / "student.pt", 1, tmp_path / "tuned", num_envs=16)
    assert tuned["design"] == list(DESIGN)
    bundle = make_bundle(deploy_run, tmp_path / "bundle", force=True)  # a 1-iteration student falls
    design = json.loads((tmp_path / "bundle" / "design.json").read_text())
    assert bundle["design"] == list(DESIGN) and (design["thigh_m"], design["shin_m"]) == DESIGN
    assert design["task"] == "locomotion_deploy"
    assert design["fitness"]["design_source"]["source"] == "the run's own answer (the fixed design of serl train)"


def test_a_run_of_another_tracking_kernel_is_not_resumed(deploy_run: Path, tmp_path: Path) -> None:
    """A deployment teacher started before the task's kernel was sharpened (its run_config has
    no tracking_sigma: 0.25, every task's kernel then) is another run: --resume refuses it."""
    old = tmp_path / "old"
    shutil.copytree(deploy_run, old)
    rc = json.loads((old / "run_config.json").read_text())
    assert rc["tracking_sigma"] == 0.05
    del rc["tracking_sigma"]
    (old / "run_config.json").write_text(json.dumps(rc))
    with pytest.raises(ValueError, match="tracking_sigma"):
        train("wow_orin", "locomotion_deploy", TINY, 0, old, design=DESIGN, draws="per_robot", resume=True)


def test_a_warm_start_takes_the_actor_and_critic_only(deploy_run: Path, tmp_path: Path) -> None:
    start = evolve_checkpoint(deploy_run / "checkpoint.pt")
    env = make_env(TINY, "locomotion_deploy", np.array([DESIGN]), seed=0, envs_per_individual=4)
    runner = make_runner(env, train_cfg_for(TINY), log_dir=None)
    load_weights(runner, start, deploy_run / "checkpoint.pt")
    for name, saved in start["alg"]["actor_state_dict"].items():
        assert torch.equal(runner.alg.actor.state_dict()[name], saved), name
    assert runner.current_learning_iteration == 0
    broken = {**start, "alg": {**start["alg"], "actor_state_dict": {}}}
    with pytest.raises(RunFileError, match="do not fit"):
        load_weights(runner, broken, tmp_path / "other.pt")
    out = tmp_path / "warm"
    train("wow_orin", "locomotion_deploy", TINY, 0, out, design=DESIGN, draws="per_robot",
          warm_start=deploy_run / "checkpoint.pt")
    assert json.loads((out / "run_config.json").read_text())["warm_start"] == str(deploy_run / "checkpoint.pt")
