"""Running the installed `wow-orin-hil` for a test: its own ROS domain, a kept calibration
shared by the module, the report from the JSON line."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import os
import subprocess
from pathlib import Path
from typing import Any

from wow_orin_hil.plant_table import TRUE_TABLE, PlantTable, load_table

from wow_orin_description import load_robot

_ROOT_CONFTEST = Path(__file__).resolve().parents[3] / "tests" / "conftest.py"
_spec = importlib.util.spec_from_file_location("_wow_orin_root_conftest", _ROOT_CONFTEST)
_root = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_root)

ROOT = Path(__file__).resolve().parents[3]
EXE = ROOT / "install" / "wow_orin_hil" / "lib" / "wow_orin_hil" / "wow-orin-hil"
ROBOT = load_robot()


def true_table() -> PlantTable:
    return load_table(TRUE_TABLE, ROBOT)


def changed(table: PlantTable, joint: str, **fields: Any) -> PlantTable:
    """The table with one motor's fields changed (a wiring mistake)."""
    return dataclasses.replace(table, motors=tuple(
        dataclasses.replace(m, **fields) if m.joint == joint else m for m in table.motors))


def run_hil(key: str, tmp: Path, calibration: Path, *args: str, timeout: float = 240.0) -> dict:
    """`wow-orin-hil --json --no-sim` in its own ROS domain; the report (AssertionError
    with the output's tail if there is none)."""
    if not EXE.exists():
        raise AssertionError(f"{EXE} missing: run scripts/setup.sh (colcon build) first")
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    domain = _root.ros_domain_id(key, 120)
    cmd = [str(EXE), "--json", "--no-sim", "--calibration-file", str(calibration),
           "--logdir", str(tmp / "logs"), "--domain-id", str(domain), *args]
    p = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
    lines = [x for x in p.stdout.strip().splitlines() if x.startswith("{")]
    assert p.returncode == 0 and lines, f"exit {p.returncode}: {p.stdout[-800:]} {p.stderr[-1500:]}"
    return json.loads(lines[-1])
