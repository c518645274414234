"""Running the installed `wow-orin-hil` for a test: its own ROS domain, a kept calibration
shared by the module, the report from the JSON line."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import os
import signal
import subprocess
import time
from pathlib import Path
from typing import Any

from wow_orin_description import load_robot
from wow_orin_hil.plant_table import TRUE_TABLE, PlantTable, load_table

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
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    try:
        stdout, stderr = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        # A hang: every thread's stack (faulthandler, SIGUSR1), then the run and the nodes it
        # started are killed together, so none lives on into the next test.
        p.send_signal(signal.SIGUSR1)
        time.sleep(1.0)
        os.killpg(p.pid, signal.SIGKILL)
        stdout, stderr = p.communicate()
        raise AssertionError(f"no report within {timeout:g} s; its threads:\n{stderr[-6000:]}") from None
    lines = [x for x in stdout.strip().splitlines() if x.startswith("{")]
    assert p.returncode == 0 and lines, f"exit {p.returncode}: {stdout[-800:]} {stderr[-1500:]}"
    return json.loads(lines[-1])
