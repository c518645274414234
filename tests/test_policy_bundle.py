"""Issue 5 must-shows without ROS: bad bundles give one clear error; TorchScript = eager;
the runtime imports neither serl_codesign nor rsl_rl."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest
import torch
import yaml
from policy_util import make_bundle, make_student
from wow_orin_policy.bundle import BundleError, load_bundle
from wow_orin_policy.observation import OBS_DIM


@pytest.fixture(scope="module")
def good_bundle(tmp_path_factory):
    return make_bundle(tmp_path_factory.mktemp("bundle") / "b")


@pytest.fixture
def bundle_copy(good_bundle, tmp_path):
    dst = tmp_path / "copy"
    shutil.copytree(good_bundle, dst)
    return dst


def _edit_yaml(path, fn) -> None:
    d = yaml.safe_load(path.read_text())
    fn(d)
    path.write_text(yaml.safe_dump(d, sort_keys=False))


def test_roundtrip(good_bundle) -> None:
    b = load_bundle(good_bundle)
    assert (b.thigh, b.shin, b.task, len(b.joint_names)) == (0.31, 0.36, "locomotion", 9)
    assert b.observation.dim == OBS_DIM and b.control_dt == 0.02
    assert set(b.versions) >= {"python", "torch", "numpy"}


def _one_error(path, *words: str) -> str:
    with pytest.raises(BundleError) as e:
        load_bundle(path)
    msg = str(e.value)
    assert "\n" not in msg, msg
    for w in words:
        assert w in msg, msg
    return msg


def test_missing_file(bundle_copy) -> None:
    (bundle_copy / "student.pt").unlink()
    _one_error(bundle_copy, "student.pt", "missing")


def test_wrong_joint_count(bundle_copy) -> None:
    _edit_yaml(bundle_copy / "policy.yaml", lambda d: d["joint_names"].pop())
    _one_error(bundle_copy, "policy.yaml", "joint_names", "8 joints")


def test_wrong_joint_names(bundle_copy) -> None:
    def swap(d):
        d["joint_names"][0], d["joint_names"][1] = d["joint_names"][1], d["joint_names"][0]
    _edit_yaml(bundle_copy / "policy.yaml", swap)
    _one_error(bundle_copy, "policy.yaml", "joint_names", "joint table")


def test_wrong_observation_size(bundle_copy) -> None:
    _edit_yaml(bundle_copy / "policy.yaml", lambda d: d["observation"].update(dim=40))
    _one_error(bundle_copy, "policy.yaml", "observation.dim", "40")


def test_wrong_student_input_dim(bundle_copy) -> None:
    _edit_yaml(bundle_copy / "policy.yaml", lambda d: d["student"].update(input_dim=45))
    _one_error(bundle_copy, "policy.yaml", "student.input_dim")


def test_student_output_mismatch(bundle_copy) -> None:
    class Wrong(torch.nn.Module):
        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return x[:, :10]

        @torch.jit.export
        def reset(self) -> None:
            pass

    torch.jit.script(Wrong()).save(str(bundle_copy / "student.pt"))
    _one_error(bundle_copy, "student.pt", "outputs", "(1, 10)")


def test_design_outside_space(bundle_copy) -> None:
    f = bundle_copy / "design.json"
    d = json.loads(f.read_text())
    d["thigh_m"] = 0.55
    f.write_text(json.dumps(d))
    _one_error(bundle_copy, "design.json", "thigh_m")


def test_torchscript_matches_eager(good_bundle) -> None:
    eager = make_student(0).eval()
    scripted = load_bundle(good_bundle).student
    rng = np.random.default_rng(1)
    worst = 0.0
    with torch.no_grad():
        eager.reset()
        scripted.reset()
        for _ in range(200):
            o = torch.from_numpy(rng.normal(0, 1, (1, OBS_DIM)).astype(np.float32))
            worst = max(worst, float((eager(o) - scripted(o)).abs().max()))
    assert worst < 1e-5, worst


def test_runtime_imports_no_training_code() -> None:
    code = ("import sys, wow_orin_policy.policy_node, wow_orin_policy.bundle; "
            "print([m for m in sys.modules if m.split('.')[0] in ('serl_codesign', 'rsl_rl')])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]", out.stdout
