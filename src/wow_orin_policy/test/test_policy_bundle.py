"""The bundle contract without ROS: bad bundles give one clear error; the runtime's student
(built from policy.yaml's layout, weights from student.safetensors) equals the training
network; the runtime imports neither serl_codesign nor rsl_rl.

Hostile and broken bundles: no file in a bundle runs code, every bad file or absurd value
gives one BundleError line that never echoes the value whole, and parser bombs (YAML
aliases, deep nesting, XML entities, huge numbers) are refused with bounded memory. Each
case asserts that no payload ran and that the error is one line."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import torch
import yaml
from policy_util import ALIAS_BOMB, PicklePayload, WritesAFile, make_bundle
from safetensors.torch import save_file

from wow_orin_policy.bundle import BundleError, load_bundle
from wow_orin_policy.networks import DeployableStudent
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


def _one_error(path, *words: str, max_len: int = 600) -> str:
    with pytest.raises(BundleError) as e:
        load_bundle(path)
    msg = str(e.value)
    assert "\n" not in msg and len(msg) <= max_len + len(str(path)), msg[:1000]
    for w in words:
        assert w in msg, msg
    return msg


def test_missing_file(bundle_copy) -> None:
    (bundle_copy / "student.safetensors").unlink()
    _one_error(bundle_copy, "student.safetensors", "missing")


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


def test_weights_of_another_layout(bundle_copy) -> None:
    """The file's tensors must be exactly the layout's: another width is refused by name."""
    other = DeployableStudent(OBS_DIM, [32, 16], 16, [32])
    save_file(other.weights(), str(bundle_copy / "student.safetensors"))
    _one_error(bundle_copy, "student.safetensors", "rnn.weight_ih_l0", "shape")


def test_layout_that_does_not_fit(bundle_copy) -> None:
    _edit_yaml(bundle_copy / "policy.yaml", lambda d: d["student"]["layout"].update(head_dims=[64]))
    _one_error(bundle_copy, "student.safetensors", "head.0.weight")


def test_design_outside_space(bundle_copy) -> None:
    f = bundle_copy / "design.json"
    d = json.loads(f.read_text())
    d["thigh_m"] = 0.55
    f.write_text(json.dumps(d))
    _one_error(bundle_copy, "design.json", "thigh_m")


@pytest.mark.parametrize("memory,history", [(False, 1), (True, 1), (True, 3)])
def test_runtime_student_matches_the_network_it_was_written_from(tmp_path, memory, history) -> None:
    """Same outputs over a 200-step sequence (GRU state and frame history carried, one reset
    in the middle): the runtime rebuilt the network from the layout, not from code."""
    torch.manual_seed(3)
    written = DeployableStudent(OBS_DIM, [32, 16], 24, [32, 16], estimator_memory=memory,
                                estimator_history=history).eval()
    b = load_bundle(make_bundle(tmp_path / "b", student=written))
    assert b.layout == written.layout and b.student is not written
    rng = np.random.default_rng(1)
    worst = 0.0
    with torch.no_grad():
        written.reset()
        b.student.reset()
        for k in range(200):
            if k == 120:
                written.reset()
                b.student.reset()
            o = torch.from_numpy(rng.normal(0, 1, (1, OBS_DIM)).astype(np.float32))
            worst = max(worst, float((written(o) - b.student(o)).abs().max()))
    assert worst == 0.0, worst


def test_runtime_imports_no_training_code() -> None:
    code = ("import sys, wow_orin_policy.policy_node, wow_orin_policy.bundle; "
            "print([m for m in sys.modules if m.split('.')[0] in ('serl_codesign', 'rsl_rl')])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]", out.stdout


# -- model files that could run code -----------------------------------------------------------
def test_torchscript_student_named_by_policy_yaml_is_refused_not_run(bundle_copy, tmp_path) -> None:
    marker = tmp_path / "written_by_torchscript"
    torch.jit.script(WritesAFile(str(marker))).save(str(bundle_copy / "student.pt"))
    assert not marker.exists()
    _edit_yaml(bundle_copy / "policy.yaml", lambda d: d["student"].update(file="student.pt", format="torchscript"))
    _one_error(bundle_copy, "student.file", "never a TorchScript or pickle file")
    assert not marker.exists()


def test_format_1_bundle_is_refused_with_the_fix(bundle_copy, tmp_path) -> None:
    """A bundle as format 1 wrote it (TorchScript student.pt, no safetensors)."""
    marker = tmp_path / "written_by_torchscript"
    torch.jit.script(WritesAFile(str(marker))).save(str(bundle_copy / "student.pt"))
    (bundle_copy / "student.safetensors").unlink()
    _one_error(bundle_copy, "student.safetensors", "missing", "serl bundle")
    _edit_yaml(bundle_copy / "policy.yaml", lambda d: d.update(format_version=1))
    _one_error(bundle_copy, "student.safetensors", "missing")
    assert not marker.exists()


def test_code_files_beside_the_weights_are_ignored_with_one_note(bundle_copy, tmp_path) -> None:
    marker_ts, marker_pkl = tmp_path / "ts", tmp_path / "pkl"
    torch.jit.script(WritesAFile(str(marker_ts))).save(str(bundle_copy / "student.pt"))
    torch.save({"x": PicklePayload(str(marker_pkl))}, bundle_copy / "policy.pkl")
    b = load_bundle(bundle_copy)
    with torch.no_grad():
        b.student.reset()
        b.student(torch.zeros(1, 38))
    assert len(b.notes) == 1 and "\n" not in b.notes[0], b.notes
    assert "ignored policy.pkl, student.pt" in b.notes[0] and "never loaded" in b.notes[0]
    assert not marker_ts.exists() and not marker_pkl.exists()


def test_pickle_as_weights_file_is_refused_not_run(bundle_copy, tmp_path) -> None:
    marker = tmp_path / "written_by_pickle"
    torch.save({"head.0.weight": PicklePayload(str(marker))}, bundle_copy / "student.safetensors")
    _one_error(bundle_copy, "student.safetensors", "not a safetensors file")
    assert not marker.exists()


def test_yaml_python_tag_is_refused_not_run(bundle_copy, tmp_path) -> None:
    marker = tmp_path / "written_by_yaml"
    f = bundle_copy / "policy.yaml"
    f.write_text(f.read_text() + f"evil: !!python/object/apply:os.system ['touch {marker}']\n")
    _one_error(bundle_copy, "policy.yaml", "not valid YAML")
    assert not marker.exists()


@pytest.mark.parametrize("damage", ["truncated", "junk", "empty", "huge_header", "nan", "float64", "extra_tensor"])
def test_broken_weights_file(bundle_copy, damage) -> None:
    from safetensors.torch import load_file

    f = bundle_copy / "student.safetensors"
    data = f.read_bytes()
    tensors = load_file(str(f))
    if damage == "truncated":
        f.write_bytes(data[: len(data) // 2])
    elif damage == "junk":
        f.write_bytes(os.urandom(4096))
    elif damage == "empty":
        f.write_bytes(b"")
    elif damage == "huge_header":  # claims a 2^60-byte JSON header
        f.write_bytes((1 << 60).to_bytes(8, "little") + b"{}")
    elif damage == "nan":
        tensors["head.0.weight"][0, 0] = float("nan")
        save_file(tensors, str(f))
    elif damage == "float64":
        tensors["head.0.bias"] = tensors["head.0.bias"].double()
        save_file(tensors, str(f))
    elif damage == "extra_tensor":
        tensors["backdoor"] = torch.zeros(3)
        save_file(tensors, str(f))
    _one_error(bundle_copy, "student.safetensors")


def test_oversized_weights_file_is_refused_before_reading(bundle_copy) -> None:
    with (bundle_copy / "student.safetensors").open("ab") as fh:
        fh.truncate(64 << 20)  # sparse: 64 MiB for a layout that needs ~60 kB
    _one_error(bundle_copy, "student.safetensors", "bytes, more than the layout")


# -- parser bombs -------------------------------------------------------------------------------
BOMBS = {
    "alias_bomb": ("policy.yaml", ALIAS_BOMB, "aliases"),
    "alias_in_a_field": ("policy.yaml", None, "aliases"),  # filled in below: the real file + *alias
    "deep_yaml_flow": ("policy.yaml", "x: " + "[" * 5000 + "]" * 5000 + "\n", "nested deeper"),
    "deep_yaml_block": ("policy.yaml", "".join("  " * i + f"k{i}:\n" for i in range(100)), "nested deeper"),
    "huge_int_yaml": ("policy.yaml", "format_version: " + "9" * 10_000 + "\n", "not valid YAML"),
    "not_utf8": ("policy.yaml", b"\xff\xfe" * 100, "not UTF-8"),
    "oversized_yaml": ("policy.yaml", "k: 1\n" * 400_000, "bytes, more than"),
    "many_keys_at_the_cap": ("policy.yaml", "".join(f"k{i}: 1\n" for i in range(1800)), "format_version"),
    "deep_json": ("design.json", "[" * 200_000 + "]" * 200_000, "not valid JSON"),
    "huge_int_json": ("design.json", '{"thigh_m": ' + "9" * 100_000 + "}", "not valid JSON"),
    "json_list": ("design.json", "[1, 2, 3]", "JSON object"),
    "xml_entities": ("robot.xml", '<?xml version="1.0"?><!DOCTYPE m [<!ENTITY a "aaaaaaaaaa">'
                     + "".join(f'<!ENTITY {chr(98 + i)} "' + f"&{chr(97 + i)};" * 10 + '">' for i in range(8))
                     + ']><mujoco>&i;</mujoco>', "DOCTYPE"),
}


@pytest.mark.parametrize("case", sorted(BOMBS))
def test_parser_bombs_fail_fast_with_bounded_memory(bundle_copy, case) -> None:
    """In a fresh interpreter (a hang or a memory blow-up must not take the test run with it):
    one BundleError line naming the file, with at most 64 MB more peak memory. How fast is
    measured by benchmarks/policy_inference.py (hostile_ms); here only a hang guard."""
    file, content, words = BOMBS[case]
    if case == "alias_in_a_field":
        content = (bundle_copy / "policy.yaml").read_text().replace("action_scale: 0.1", "action_scale: &s 0.1")
        content += "kp_copy: *s\n"
    path = bundle_copy / file
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    code = textwrap.dedent(f"""
        import resource, sys
        from wow_orin_policy.bundle import BundleError, load_bundle
        before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        try:
            load_bundle({str(bundle_copy)!r})
            print("LOADED")
        except BundleError as e:
            print("ERROR", e)
        print("GROWTH_KB", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before)
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr[-2000:]
    lines = r.stdout.strip().splitlines()
    assert len(lines) == 2 and lines[0].startswith("ERROR "), r.stdout[-2000:]
    assert file in lines[0] and words in lines[0] and len(lines[0]) < 400 + len(str(bundle_copy)), lines[0][:1000]
    assert int(lines[1].split()[1]) < 64 * 1024, lines[1]


# -- untrusted values are never formatted whole ---------------------------------------------------
@pytest.mark.parametrize("field,value", [
    ("joint_names", ["x" * 1_500] * 9),
    ("default_pose", "p" * 12_000),
    ("commands", {"vx": ["a" * 12_000, 1]}),
    ("estimator", {"type": "k" * 12_000}),
    ("student", {"file": "s" * 12_000}),
])
def test_huge_values_are_abbreviated_in_the_message(bundle_copy, field, value) -> None:
    _edit_yaml(bundle_copy / "policy.yaml", lambda d: d.update({field: value}))
    _one_error(bundle_copy, "policy.yaml", field.split(".")[0])


def test_huge_task_name_is_abbreviated(bundle_copy) -> None:
    f = bundle_copy / "design.json"
    d = json.loads(f.read_text())
    d["task"] = "t" * 500_000
    f.write_text(json.dumps(d))
    _one_error(bundle_copy, "design.json", "task")


def test_overlong_bundle_path(tmp_path) -> None:
    with pytest.raises(BundleError) as e:
        load_bundle(tmp_path / ("d" * 100_000))
    assert "\n" not in str(e.value) and len(str(e.value)) < 400


# -- physically absurd values -----------------------------------------------------------------------
ABSURD = {
    "kp_1e12": lambda d: d["kp"].__setitem__(3, 1e12),
    "kp_negative": lambda d: d["kp"].__setitem__(0, -5.0),
    "kd_1e9": lambda d: d["kd"].__setitem__(0, 1e9),
    "kd_negative": lambda d: d["kd"].__setitem__(0, -1.0),
    "action_scale_1e6": lambda d: d.update(action_scale=1e6),
    "action_scale_x_clip": lambda d: d.update(action_scale=0.9, action_clip=50.0),
    "action_clip_0": lambda d: d.update(action_clip=0.0),
    "control_dt_1e-12": lambda d: d.update(control_dt=1e-12),
    "control_dt_1e3": lambda d: d.update(control_dt=1e3),
    "control_dt_string": lambda d: d.update(control_dt="0.02"),
    "command_vx_1e9": lambda d: d.update(commands={"vx": [-1e9, 1e9]}),
    "command_yaw_1e9": lambda d: d.update(commands={"yaw_rate": [0.0, 1e9]}),
    "command_inverted": lambda d: d.update(commands={"vy": [0.5, -0.5]}),
    "command_unknown": lambda d: d.update(commands={"vz": [0.0, 1.0]}),
    "estimator_noise_1e30": lambda d: d["estimator"].update(process_noise_acc=1e30),
    "estimator_std_0": lambda d: d["estimator"].update(initial_std=0.0),
    "observation_scale_1e30": lambda d: d["observation"].update(joint_vel_scale=1e30),
    "observation_scale_string": lambda d: d["observation"].update(ang_vel_scale="big"),
    "gait_period_1e-9": lambda d: d["observation"].update(gait_period_s=1e-9),
    "noise_negative": lambda d: d["observation"].update(noise_joint_vel=-1.0),
    "command_scale_short": lambda d: d["observation"].update(command_scale=[1.0]),
    "layout_width_1e9": lambda d: d["student"]["layout"].update(rnn_hidden_dim=10**9),
    "layout_depth_1000": lambda d: d["student"]["layout"].update(head_dims=[8] * 1000),
    "layout_history_1e6": lambda d: d["student"]["layout"].update(estimator_history=10**6),
    "layout_activation": lambda d: d["student"]["layout"].update(activation="relu"),
    "layout_float_width": lambda d: d["student"]["layout"].update(rnn_hidden_dim=32.5),
    "layout_missing": lambda d: d["student"].pop("layout"),
    "layout_unknown_key": lambda d: d["student"]["layout"].update(exec="import os"),
    "format_version_99": lambda d: d.update(format_version=99),
}


@pytest.mark.parametrize("case", sorted(ABSURD))
def test_absurd_values_are_refused(bundle_copy, case) -> None:
    _edit_yaml(bundle_copy / "policy.yaml", ABSURD[case])
    _one_error(bundle_copy, "policy.yaml")

