"""Zero-offset calibration: the A1 encoder's zero moves at every power-up.

With the robot held in a known pose (by default the joint table's default pose, or a jig
/ hard-stop pose given as a parameter), each motor's output angle is read and its offset
becomes `q_out - direction · ratio · q_pose`, i.e. the output angle at joint zero (the
convention of `transmission.py`). The result is a small YAML file that the hw node loads
at start (parameter `calibration_file`).
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from pathlib import Path

import yaml

from wow_orin_hw.transmission import JointDrive


def compute_offsets(drives: Sequence[JointDrive], q_out: Sequence[float],
                    pose: Sequence[float]) -> dict[str, float]:
    """Offsets (motor output rad) that make each joint read `pose` at the current angle."""
    if not len(drives) == len(q_out) == len(pose):
        raise ValueError("calibration: drives, readings and pose differ in length")
    return {d.joint.name: float(q - d.direction * d.ratio * p)
            for d, q, p in zip(drives, q_out, pose, strict=True)}


def write_offsets(path: str | Path, offsets: dict[str, float], pose: Sequence[float],
                  joint_names: Sequence[str]) -> Path:
    """Write the calibration file atomically (a crash never leaves half a file)."""
    p = Path(path).expanduser()
    p.parent.mkdir(parents=True, exist_ok=True)
    doc = {
        "written": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "convention": "offset = motor output angle (rad) when the joint is at zero",
        "pose": {n: float(q) for n, q in zip(joint_names, pose, strict=True)},
        "offsets": {k: float(v) for k, v in offsets.items()},
    }
    tmp = p.with_suffix(p.suffix + ".tmp")
    tmp.write_text(yaml.safe_dump(doc, sort_keys=False))
    os.replace(tmp, p)
    return p
