"""Phase 2 from a deployment teacher: `serl distill`, `serl finetune` and `serl bundle` take a
`serl train` run (a fixed design, no best_design.json) and keep its per-robot command draws,
so the student learns the command space its teacher learned."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from serl_codesign.bundle import make_bundle
from serl_codesign.distill import distill
from serl_codesign.finetune import finetune
from serl_codesign.presets import get_preset
from serl_codesign.train import train
from serl_codesign.training import command_draws_of, design_of

TINY = dataclasses.replace(get_preset("smoke"), warmup_iterations=2, num_evolutions=0)
DESIGN = (0.33, 0.34)


@pytest.fixture(scope="module")
def deploy_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("deploy") / "teacher"
    train("wow_orin", "locomotion_deploy", TINY, 0, out, design=DESIGN, draws="per_robot")
    return out


def test_a_train_run_answers_its_fixed_design_and_its_command_draws(deploy_run: Path, tmp_path: Path) -> None:
    assert not (deploy_run / "best_design.json").exists()
    best = design_of(deploy_run)
    assert (best["thigh_m"], best["shin_m"]) == DESIGN
    assert command_draws_of(deploy_run) == "per_robot"
    rc = json.loads((deploy_run / "run_config.json").read_text())
    (tmp_path / "run_config.json").write_text(json.dumps({**rc, "draws": "fair"}))
    assert command_draws_of(tmp_path) == "shared"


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
