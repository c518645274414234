"""run_hil: the calibration (when needed) and one HIL run inside this process's node."""

from __future__ import annotations

import argparse
import os
import sys
import threading
from pathlib import Path
from typing import Any

from wow_orin_bringup import profiles
from wow_orin_bringup.profiles import Profile
from wow_orin_description.robot import RobotSpec
from wow_orin_hil.plant_table import TRUE_TABLE, PlantTable, load_table
from wow_orin_hil.run import Run
from wow_orin_hil.session import HilNode, SessionError, state_dir, temp_dir
from wow_orin_runtime.lifecycle import run_node

GIL_SWITCH_S = 2e-4


def hil_profile(a: argparse.Namespace) -> Profile:
    """The demo's profile (`--profile`): short over --duration, or full (its own length)."""
    return profiles.full() if a.profile == "full" else profiles.short(a.duration, a.speed, a.yaw_rate)


def calibration_path(a: argparse.Namespace) -> Path:
    return Path(a.calibration_file) if a.calibration_file else state_dir() / "calibration.yaml"


def run_hil(a: argparse.Namespace, spec: RobotSpec, bundle: Any, table: PlantTable,
            env: dict[str, str]) -> tuple[int, dict | None]:
    """(exit code, report); the nodes run in `env` (their own ROS domain)."""
    # The emulated buses answer from Python threads beside the plant's: a short GIL switch
    # interval keeps a reply from waiting out the default 5 ms behind a plant step.
    sys.setswitchinterval(GIL_SWITCH_S)
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    logdir = Path(a.logdir) if a.logdir else temp_dir()
    logdir.mkdir(parents=True, exist_ok=True)
    cal = calibration_path(a)
    cal.parent.mkdir(parents=True, exist_ok=True)
    holder: dict[str, Any] = {}

    def make_node():
        holder["rec"] = HilNode(hil_profile(a), bundle.control_dt)
        return holder["rec"]

    def work(rec: Any, stop: threading.Event) -> None:
        if a.calibrate or not cal.exists():
            # The bench: in the jig, on the run's table with --calibrate, else the true one.
            jig = table if a.calibrate else load_table(TRUE_TABLE, spec)
            r = Run(rec, a, jig, bundle, logdir / "calibration", env, stop)
            r.logdir.mkdir(exist_ok=True)
            try:
                holder["calibration"] = r.calibrate(cal)
            finally:
                r.close()
            rec.hw_mode = ""
        run = Run(rec, a, table, bundle, logdir, env, stop)
        try:
            run.start_nodes(cal)
            outcome, reason = run.activate()
            fault = None
            if not outcome:
                outcome, reason, fault = run.stand_and_walk(a.fault)
        finally:
            run.close()
        report = run.report(outcome, reason, fault)
        report["ended_idle"] = run.ended_idle()
        report["tracebacks"] = run.nodes.tracebacks()
        holder["report"] = report

    code = run_node("wow-orin-hil", make_node, [], work=work, errors=(SessionError,))
    report = holder.get("report")
    if report is not None:
        report.update({"calibration_file": str(cal), "made_calibration": holder.get("calibration"),
                       "logdir": str(logdir), "duration_s": a.duration,
                       "bundle": str(bundle.path), "plant_table": a.plant_table or str(TRUE_TABLE),
                       "ros_domain_id": int(env["ROS_DOMAIN_ID"])})
    return code, report
