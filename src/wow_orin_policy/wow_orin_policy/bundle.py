"""The design bundle (SPEC §6): the one contract between offline training and the runtime.

`write_bundle` (called by serl_codesign) and `load_bundle` (called by the policy node)
both live here, so the file names, fields and checks cannot drift apart. Loading validates
every field and fails with ONE `BundleError` naming the file and the field.

Layout of a bundle directory:
  design.json   thigh_m, shin_m, task, seed, fitness (summary dict), versions (dict), extra
  robot.xml     MJCF for the design (wow_orin_description.build_mjcf)
  robot.urdf    URDF for the design (wow_orin_description.build_urdf)
  policy.yaml   joint_names, default_pose, action_scale, action_clip, kp, kd, control_dt,
                observation (ObservationConfig.to_dict()), student {file, input_dim, outputs},
                estimator (Kalman filter noise), commands (trained cmd_vel ranges, optional)
  student.pt    TorchScript student at batch 1: forward((1, 38)) -> (1, 12) = [action (9),
                base linear velocity estimate (3, body frame, m/s)], reset() zeroes the GRU
  student.onnx  optional
  teacher.pt    the teacher checkpoint (not loaded by the runtime)

Runtime code: imports torch, yaml and wow_orin_description only (never serl_codesign/rsl_rl).
"""

from __future__ import annotations

import copy
import importlib.metadata
import json
import math
import platform
import shutil
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml
from wow_orin_description.mjcf import build_mjcf
from wow_orin_description.robot import DesignError, check_design
from wow_orin_description.urdf import build_urdf

from wow_orin_description import load_robot
from wow_orin_policy.networks import ACTION_DIM, VELOCITY_DIM, export_student
from wow_orin_policy.observation import OBS_DIM, ObservationConfig

FORMAT_VERSION = 1
DESIGN_FILE = "design.json"
MJCF_FILE = "robot.xml"
URDF_FILE = "robot.urdf"
POLICY_FILE = "policy.yaml"
STUDENT_FILE = "student.pt"
ONNX_FILE = "student.onnx"
TEACHER_FILE = "teacher.pt"
REQUIRED_FILES = (DESIGN_FILE, MJCF_FILE, URDF_FILE, POLICY_FILE, STUDENT_FILE, TEACHER_FILE)
DEFAULT_ESTIMATOR = {
    "type": "kalman",  # state: base linear velocity (body frame); IMU acceleration predicts
    "process_noise_acc": 2.0,  # m/s² std of the IMU-driven prediction (unmodelled accel, bias)
    "measurement_noise_vel": 0.15,  # m/s std of the learned estimator's velocity
    "initial_std": 0.5,  # m/s
}
POSE_TOLERANCE = 1e-6  # default_pose must be the description's standing pose for the design


class BundleError(ValueError):
    """A missing, malformed or mismatched bundle file or field (one line, names both)."""


@dataclass
class Bundle:
    """A validated bundle; everything the runtime needs, already typed."""

    path: Path
    thigh: float
    shin: float
    task: str
    seed: int
    fitness: dict
    versions: dict
    joint_names: list[str]
    default_pose: np.ndarray  # (9,) rad, joint-table order
    action_scale: float
    action_clip: float
    kp: np.ndarray
    kd: np.ndarray
    control_dt: float
    observation: ObservationConfig
    estimator: dict
    student: torch.jit.ScriptModule = field(repr=False)
    commands: dict[str, tuple[float, float]] = field(default_factory=dict)  # trained cmd_vel ranges
    design: dict = field(default_factory=dict, repr=False)  # design.json as read
    policy: dict = field(default_factory=dict, repr=False)  # policy.yaml as read

    def targets(self, action: np.ndarray) -> np.ndarray:
        """Joint position targets: the same map as the training env (SerlEnv.targets)."""
        return self.default_pose + self.action_scale * np.clip(action, -self.action_clip, self.action_clip)


# -- writer ----------------------------------------------------------------------------------
def software_versions() -> dict[str, str]:
    """Versions of what trained the policy (recorded in design.json for reproducibility)."""
    out = {"python": platform.python_version()}
    for dist in ("torch", "numpy", "mujoco", "rsl-rl-lib", "filterpy"):
        try:
            out[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            pass
    for pkg in ("wow_orin_description", "wow_orin_sim", "wow_orin_policy", "serl_codesign"):
        try:
            out[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            pass
    return out


def write_bundle(out_dir: str | Path, thigh: float, shin: float, task: str, seed: int,
                 student_module: torch.nn.Module, teacher_checkpoint_path: str | Path | None,
                 action_scale: float, action_clip: float, control_dt: float,
                 observation_cfg: ObservationConfig, fitness_summary: dict,
                 extra: dict | None = None) -> Path:
    """Write a complete bundle and validate it by loading it back (returns the directory).

    `student_module`: a DeployableStudent (exported to TorchScript here; a copy, so the
    caller's module is untouched) or an already scripted module. `extra` (optional) keys:
    `commands` ({vx|vy|yaw_rate: [lo, hi]} trained ranges), `estimator` (Kalman settings
    overriding DEFAULT_ESTIMATOR), `kp`/`kd` (lists; default the joint table), `onnx`
    (True: also write student.onnx), `design` (dict merged into design.json's `extra`)."""
    extra = dict(extra or {})
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    spec = load_robot()
    try:
        thigh, shin = check_design(thigh, shin, spec.design_space)
    except DesignError as e:
        raise BundleError(f"write_bundle: design: {e}") from None
    design = {
        "format_version": FORMAT_VERSION,
        "thigh_m": thigh,
        "shin_m": shin,
        "task": str(task),
        "seed": int(seed),
        "fitness": dict(fitness_summary),
        "versions": software_versions(),
        "extra": dict(extra.get("design", {})),
    }
    (out / DESIGN_FILE).write_text(json.dumps(design, indent=2, default=float) + "\n")
    (out / MJCF_FILE).write_text(build_mjcf(thigh, shin, spec=spec))
    (out / URDF_FILE).write_text(build_urdf(thigh, shin, spec=spec))
    estimator = {**DEFAULT_ESTIMATOR, **extra.get("estimator", {})}
    policy: dict[str, Any] = {
        "format_version": FORMAT_VERSION,
        "joint_names": spec.joint_names,
        "default_pose": [float(x) for x in spec.default_pose(thigh, shin)],
        "action_scale": float(action_scale),
        "action_clip": float(action_clip),
        "kp": [float(x) for x in extra.get("kp", [j.kp for j in spec.joints])],
        "kd": [float(x) for x in extra.get("kd", [j.kd for j in spec.joints])],
        "control_dt": float(control_dt),
        "observation": observation_cfg.to_dict(),
        "student": {"file": STUDENT_FILE, "input_dim": OBS_DIM,
                    "outputs": {"action": ACTION_DIM, "velocity_estimate": VELOCITY_DIM}},
        "estimator": estimator,
    }
    if "commands" in extra:
        policy["commands"] = {k: [float(v[0]), float(v[1])] for k, v in extra["commands"].items()}
    (out / POLICY_FILE).write_text(yaml.safe_dump(policy, sort_keys=False))
    _write_student(student_module, out / STUDENT_FILE)
    if extra.get("onnx"):
        _write_onnx(student_module, out / ONNX_FILE)
    if teacher_checkpoint_path is not None:
        shutil.copyfile(teacher_checkpoint_path, out / TEACHER_FILE)
    elif not (out / TEACHER_FILE).exists():
        raise BundleError(f"write_bundle: {TEACHER_FILE}: teacher_checkpoint_path is required")
    load_bundle(out)
    return out


def _write_student(module: torch.nn.Module, path: Path) -> None:
    if isinstance(module, torch.jit.ScriptModule):
        module.save(str(path))
        return
    m = copy.deepcopy(module).cpu().eval()
    if hasattr(m, "reset"):
        m.reset()  # the exported memory starts at zero
    export_student(m, str(path))


def _write_onnx(module: torch.nn.Module, path: Path) -> None:
    m = copy.deepcopy(module).cpu().eval()
    torch.onnx.export(m, (torch.zeros(1, OBS_DIM),), str(path), input_names=["obs"], output_names=["out"],
                      dynamo=False)


# -- loader ----------------------------------------------------------------------------------
def _err(root: Path, file: str, fld: str | None, msg: str) -> BundleError:
    where = f"{root / file}" + (f": field {fld!r}" if fld else "")
    return BundleError(f"bundle {where}: {msg}")


def _number(root: Path, file: str, d: dict, key: str, positive: bool = False) -> float:
    if key not in d:
        raise _err(root, file, key, "missing")
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise _err(root, file, key, f"must be a finite number, got {v!r}")
    if positive and v <= 0:
        raise _err(root, file, key, f"must be > 0, got {v!r}")
    return float(v)


def _vector(root: Path, file: str, d: dict, key: str, n: int, nonneg: bool = False) -> np.ndarray:
    if key not in d:
        raise _err(root, file, key, "missing")
    v = d[key]
    if not isinstance(v, list) or not all(isinstance(x, int | float) and not isinstance(x, bool) for x in v):
        raise _err(root, file, key, f"must be a list of {n} numbers, got {v!r}")
    if len(v) != n:
        raise _err(root, file, key, f"needs {n} values (one per joint), got {len(v)}")
    a = np.asarray(v, dtype=np.float64)
    if not np.isfinite(a).all() or (nonneg and (a < 0).any()):
        raise _err(root, file, key, f"values must be finite{' and >= 0' if nonneg else ''}, got {v}")
    return a


def _read_design(root: Path) -> dict:
    f = root / DESIGN_FILE
    try:
        d = json.loads(f.read_text())
    except (OSError, ValueError) as e:
        raise _err(root, DESIGN_FILE, None, f"not valid JSON ({e})") from None
    if not isinstance(d, dict):
        raise _err(root, DESIGN_FILE, None, "must hold a JSON object")
    for k in ("thigh_m", "shin_m"):
        _number(root, DESIGN_FILE, d, k, positive=True)
    try:
        check_design(d["thigh_m"], d["shin_m"])
    except DesignError as e:
        raise _err(root, DESIGN_FILE, "thigh_m/shin_m", f"outside the design space: {e}") from None
    if not isinstance(d.get("task"), str) or not d["task"]:
        raise _err(root, DESIGN_FILE, "task", f"must be a non-empty string, got {d.get('task')!r}")
    if isinstance(d.get("seed"), bool) or not isinstance(d.get("seed"), int):
        raise _err(root, DESIGN_FILE, "seed", f"must be an integer, got {d.get('seed')!r}")
    for k in ("fitness", "versions"):
        if not isinstance(d.get(k), dict):
            raise _err(root, DESIGN_FILE, k, f"must be a dict, got {d.get(k)!r}")
    return d


def _check_model_file(root: Path, file: str, tag: str, joint_names: list[str], attr: str) -> None:
    """robot.xml / robot.urdf parse and contain every actuated joint (no MuJoCo needed)."""
    try:
        tree = ET.parse(root / file)
    except (OSError, ET.ParseError) as e:
        raise _err(root, file, None, f"not valid XML ({e})") from None
    if tree.getroot().tag != tag:
        raise _err(root, file, None, f"root element is <{tree.getroot().tag}>, expected <{tag}>")
    names = {j.get(attr) for j in tree.iter("joint")}
    missing = [n for n in joint_names if n not in names]
    if missing:
        raise _err(root, file, "joint", f"lacks the actuated joints {missing}")


def _read_policy(root: Path, thigh: float, shin: float) -> dict:
    f = root / POLICY_FILE
    try:
        p = yaml.safe_load(f.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise _err(root, POLICY_FILE, None, f"not valid YAML ({e})") from None
    if not isinstance(p, dict):
        raise _err(root, POLICY_FILE, None, "must hold a mapping")
    spec = load_robot()
    names = p.get("joint_names")
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise _err(root, POLICY_FILE, "joint_names", f"must be a list of joint names, got {names!r}")
    if len(names) != spec.num_joints:
        raise _err(root, POLICY_FILE, "joint_names",
                   f"has {len(names)} joints, the robot has {spec.num_joints}: {spec.joint_names}")
    if names != spec.joint_names:
        raise _err(root, POLICY_FILE, "joint_names",
                   f"{names} differ from the joint table (names and order) {spec.joint_names}")
    n = spec.num_joints
    pose = _vector(root, POLICY_FILE, p, "default_pose", n)
    want = np.asarray(spec.default_pose(thigh, shin))
    if np.abs(pose - want).max() > POSE_TOLERANCE:
        raise _err(root, POLICY_FILE, "default_pose",
                   f"{pose.tolist()} is not the standing pose of design {thigh}/{shin} ({want.tolist()})")
    out: dict[str, Any] = {"joint_names": names, "default_pose": pose}
    out["action_scale"] = _number(root, POLICY_FILE, p, "action_scale", positive=True)
    out["action_clip"] = _number(root, POLICY_FILE, p, "action_clip", positive=True)
    out["control_dt"] = _number(root, POLICY_FILE, p, "control_dt", positive=True)
    out["kp"] = _vector(root, POLICY_FILE, p, "kp", n, nonneg=True)
    out["kd"] = _vector(root, POLICY_FILE, p, "kd", n, nonneg=True)

    o = p.get("observation")
    if not isinstance(o, dict):
        raise _err(root, POLICY_FILE, "observation", f"must be a mapping (ObservationConfig), got {o!r}")
    if o.get("dim", OBS_DIM) != OBS_DIM:
        raise _err(root, POLICY_FILE, "observation.dim", f"is {o.get('dim')!r}, this software builds {OBS_DIM}")
    unknown = set(o) - set(ObservationConfig.__dataclass_fields__) - {"terms", "dim"}
    if unknown:
        raise _err(root, POLICY_FILE, "observation", f"unknown keys {sorted(unknown)}")
    try:
        out["observation"] = ObservationConfig.from_dict(o)
    except (ValueError, TypeError, KeyError) as e:
        raise _err(root, POLICY_FILE, "observation", str(e)) from None

    s = p.get("student")
    if not isinstance(s, dict):
        raise _err(root, POLICY_FILE, "student", f"must be a mapping, got {s!r}")
    if s.get("file") != STUDENT_FILE:
        raise _err(root, POLICY_FILE, "student.file", f"must be {STUDENT_FILE!r}, got {s.get('file')!r}")
    if s.get("input_dim") != OBS_DIM:
        raise _err(root, POLICY_FILE, "student.input_dim",
                   f"is {s.get('input_dim')!r}, the observation has {OBS_DIM} values")
    want_out = {"action": ACTION_DIM, "velocity_estimate": VELOCITY_DIM}
    if s.get("outputs") != want_out:
        raise _err(root, POLICY_FILE, "student.outputs", f"must be {want_out}, got {s.get('outputs')!r}")

    est = p.get("estimator")
    if not isinstance(est, dict):
        raise _err(root, POLICY_FILE, "estimator", f"must be a mapping, got {est!r}")
    if est.get("type") != "kalman":
        raise _err(root, POLICY_FILE, "estimator.type", f"must be 'kalman', got {est.get('type')!r}")
    for k in ("process_noise_acc", "measurement_noise_vel", "initial_std"):
        _number(root, POLICY_FILE, est, k, positive=True)
    out["estimator"] = dict(est)

    cmds: dict[str, tuple[float, float]] = {}
    raw = p.get("commands", {}) or {}
    if not isinstance(raw, dict):
        raise _err(root, POLICY_FILE, "commands", f"must be a mapping of [lo, hi] ranges, got {raw!r}")
    for k, v in raw.items():
        ok = (k in ("vx", "vy", "yaw_rate") and isinstance(v, list) and len(v) == 2
              and all(isinstance(x, int | float) and math.isfinite(x) for x in v) and v[0] <= v[1])
        if not ok:
            raise _err(root, POLICY_FILE, f"commands.{k}", f"must be vx|vy|yaw_rate: [lo, hi], got {v!r}")
        cmds[k] = (float(v[0]), float(v[1]))
    out["commands"] = cmds
    out["raw"] = p
    return out


def _load_student(root: Path) -> torch.jit.ScriptModule:
    """Load student.pt and run one zero observation: the output size is checked, not assumed."""
    try:
        m = torch.jit.load(str(root / STUDENT_FILE), map_location="cpu")
    except Exception as e:  # torch raises RuntimeError/ValueError/zip errors for bad files
        raise _err(root, STUDENT_FILE, None, f"not a TorchScript module ({type(e).__name__}: "
                   f"{str(e).splitlines()[0] if str(e) else ''})") from None
    if not hasattr(m, "reset"):
        raise _err(root, STUDENT_FILE, "reset", "the module has no reset() method (GRU memory)")
    m.eval()
    try:
        with torch.no_grad():
            m.reset()
            y = m(torch.zeros(1, OBS_DIM))
            m.reset()
    except Exception as e:
        raise _err(root, STUDENT_FILE, "forward", f"fails on a (1, {OBS_DIM}) input "
                   f"({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''})") from None
    want = ACTION_DIM + VELOCITY_DIM
    if not isinstance(y, torch.Tensor) or tuple(y.shape) != (1, want):
        shape = tuple(y.shape) if isinstance(y, torch.Tensor) else type(y).__name__
        raise _err(root, STUDENT_FILE, "outputs", f"forward gives {shape}, expected (1, {want}) = "
                   f"action {ACTION_DIM} + velocity_estimate {VELOCITY_DIM}")
    if not torch.isfinite(y).all():
        raise _err(root, STUDENT_FILE, "outputs", "non-finite output for a zero observation")
    return m


def load_bundle(path: str | Path) -> Bundle:
    """Read and validate a bundle directory; any problem raises one BundleError."""
    root = Path(path)
    if not root.is_dir():
        raise BundleError(f"bundle {root}: not a directory (write one with `serl bundle`)")
    missing = [f for f in REQUIRED_FILES if not (root / f).is_file()]
    if missing:
        raise _err(root, missing[0], None, f"missing (required files: {', '.join(REQUIRED_FILES)})")
    d = _read_design(root)
    thigh, shin = float(d["thigh_m"]), float(d["shin_m"])
    p = _read_policy(root, thigh, shin)
    _check_model_file(root, MJCF_FILE, "mujoco", p["joint_names"], "name")
    _check_model_file(root, URDF_FILE, "robot", p["joint_names"], "name")
    student = _load_student(root)
    return Bundle(path=root, thigh=thigh, shin=shin, task=d["task"], seed=d["seed"], fitness=d["fitness"],
                  versions=d["versions"], joint_names=p["joint_names"], default_pose=p["default_pose"],
                  action_scale=p["action_scale"], action_clip=p["action_clip"], kp=p["kp"], kd=p["kd"],
                  control_dt=p["control_dt"], observation=p["observation"], estimator=p["estimator"],
                  student=student, commands=p["commands"], design=d, policy=p["raw"])
