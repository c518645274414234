"""The Warp backend against the MuJoCo backend under the committed teacher (results/locomotion_cpu),
on Warp's CPU device: open-loop windows and closed-loop statistics within backend_parity's
stated tolerances, for 4 designs with and without randomisation (one Warp model per
condition, the designs batched across its worlds). The backend is part of a run: --resume
refuses a switch, and a teacher evaluates on the other backend."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from serl_codesign.backend_parity import DESIGNS, TOLERANCE, parity
from serl_codesign.cli import main
from serl_codesign.run_loop import check_resumable

ROOT = Path(__file__).resolve().parents[3]
TEACHER = ROOT / "results" / "locomotion_cpu"


def test_warp_backend_matches_mujoco_under_the_teacher(warp_kernels) -> None:
    result = parity(TEACHER, replicas=8)
    for name, cond in result["conditions"].items():
        assert cond["windows_valid"] >= len(DESIGNS) * 8 // 2, name  # most robots upright through both windows
        assert cond["overflow_worlds"] == 0, name
        assert cond["within_tolerance"] == dict.fromkeys(TOLERANCE, True), (name, cond)
    assert result["ok"]


def test_resume_refuses_a_backend_switch(tmp_path: Path) -> None:
    """A run's backend is its identity; runs from before the option count as mujoco."""
    before = {"task": "locomotion", "preset": "smoke", "seed": 0}
    check_resumable(before, {**before, "backend": "mujoco"}, tmp_path)
    with pytest.raises(ValueError, match="backend='warp'"):
        check_resumable(before, {**before, "backend": "warp"}, tmp_path)
    with pytest.raises(ValueError, match="backend='mujoco'"):
        check_resumable({**before, "backend": "warp"}, {**before, "backend": "mujoco"}, tmp_path)


def test_a_warp_run_evaluates_on_the_mujoco_backend(tmp_path: Path, capsys) -> None:
    """`serl evaluate --backend mujoco` on a run that says it trained on Warp: the teacher loads
    and the metrics say which backend measured them."""
    run = tmp_path / "run"
    run.mkdir()
    for f in ("run_config.json", "best_design.json", "teacher.pt"):
        shutil.copy(TEACHER / f, run / f)
    config = json.loads((run / "run_config.json").read_text())
    (run / "run_config.json").write_text(json.dumps({**config, "backend": "warp"}))
    assert main(["evaluate", "--run", str(run), "--backend", "mujoco", "--num-envs", "2", "--episodes", "1",
                 "--episode-s", "0.1"]) == 0
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["backend"] == "mujoco" and metrics["fall_rate"] is not None
