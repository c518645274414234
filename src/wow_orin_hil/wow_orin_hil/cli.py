"""`wow-orin-hil`: the real nodes walk a MuJoCo plant through emulated devices.

    wow-orin-hil --duration 20 --json [--profile full] [--plant-table FILE] [--fault FAULT] [--calibrate]
    wow-orin-hil --write-plant-table FILE

Calibration is done once, as on the bench: the plant holds the calibration pose with the
true wiring table and hw_node's ~/calibrate writes the calibration file, which is kept
(`--calibration-file`, default in ~/.local/state/wow_orin_hil/). A run given
`--plant-table` uses that kept calibration, so a changed table stands for a robot that
changed after its calibration; only `--calibrate` makes a new one (on the given table).
Every run powers up with new rotor-turn counts, resolves them (hw_node), checks the pose,
then damping -> activate -> stand -> the demo's cmd_vel profile -> shutdown, and prints a
report (JSON with --json) with `sim`: the same figures for the pure-sim run
(`wow-orin-demo`, lockstep) of the same bundle, profile and seed (cached per bundle).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from wow_orin_runtime.argtypes import ArgumentParser, number

SIM_KEYS = ("distance_m", "falls", "tracking_error_mps")


def parse(argv: list[str] | None) -> argparse.Namespace:
    ap = ArgumentParser(prog="wow-orin-hil", description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=number(float, 0, 600, lo_open=True), default=20.0,
                    help="seconds of the cmd_vel profile, sim time (default 20)")
    ap.add_argument("--json", action="store_true", help="the report as JSON on the last line")
    ap.add_argument("--profile", choices=("short", "full"), default="short",
                    help="the demo's cmd_vel profile (wow-orin-demo --profile): short over --duration "
                         "with --speed and --yaw-rate; full: stand, a push standing, forward, turn in "
                         "place, sideways, backward, stand 60 s (91 s; --duration, --speed and "
                         "--yaw-rate not used); the report's `phases` has each phase's figures")
    ap.add_argument("--plant-table", help="the plant's wiring table (default: the true one)")
    ap.add_argument("--write-plant-table", metavar="FILE", help="write the true table and exit")
    ap.add_argument("--fault", help="inject mid-stride: no_reply[:BUS/ID], crc_burst[:BUS/ID], "
                                    "overheat[:BUS/ID], imu_silent, policy_killed")
    ap.add_argument("--calibrate", action="store_true",
                    help="make a new calibration (in the jig, on the run's table) first")
    ap.add_argument("--calibration-file", help="the kept calibration (default: in the state dir)")
    ap.add_argument("--bundle", help="design bundle (default bundles/wow_orin_serl)")
    ap.add_argument("--bus-config", help="the driver's bus map (default: wow_orin_hw's)")
    ap.add_argument("--stand-s", type=number(float, 0, 60), default=2.0,
                    help="standing after activation before the profile, sim s (default 2)")
    ap.add_argument("--speed", type=number(float, -3.0, 3.0), default=0.4)
    ap.add_argument("--yaw-rate", type=number(float, -5.0, 5.0), default=0.3)
    ap.add_argument("--seed", type=number(int, 0, 2**31), default=None,
                    help="power-up turns and IMU noise (default: new random ones every run)")
    ap.add_argument("--no-sim", action="store_true", help="skip the pure-sim comparison run")
    ap.add_argument("--bag", help="record a bag (wow_orin_bag record -o BAG) of the run")
    ap.add_argument("--logdir", help="the nodes' logs (default: a new temporary directory)")
    ap.add_argument("--domain-id", type=number(int, 0, 232), help="ROS_DOMAIN_ID")
    a = ap.parse_args(argv)
    if a.profile == "full":
        from wow_orin_bringup.profiles import full

        a.duration = full().total_s
    if a.fault:
        from wow_orin_hil.faults import FaultSpec

        try:
            a.fault = FaultSpec.parse(a.fault)
        except ValueError as e:
            ap.error(str(e))
    return a


def bundle_key(bundle: Any, a: argparse.Namespace) -> str:
    h = hashlib.sha256()
    for f in ("design.json", "student.safetensors", "policy.yaml"):
        p = Path(bundle.path) / f
        if p.exists():
            h.update(p.read_bytes())
    if a.profile == "full":
        return f"{h.hexdigest()[:16]}|full"
    return f"{h.hexdigest()[:16]}|{a.duration:g}|{a.speed:g}|{a.yaw_rate:g}"


def sim_figures(a: argparse.Namespace, bundle: Any, env: dict[str, str], logdir: Path) -> dict:
    """The pure-sim run of the same bundle and profile (wow-orin-demo, lockstep: the same
    figures every time, so cached per bundle and profile)."""
    from wow_orin_bringup.demo import executable
    from wow_orin_hil.session import state_dir

    cache = state_dir() / "sim_cache.json"
    key = bundle_key(bundle, a)
    try:
        known = json.loads(cache.read_text())
    except (OSError, ValueError):
        known = {}
    if key in known:
        return {**known[key], "cached": True}
    cmd = [executable("wow_orin_bringup", "wow-orin-demo"), "--duration", str(a.duration),
           "--speed", str(a.speed), "--yaw-rate", str(a.yaw_rate), "--profile", a.profile,
           "--bundle", str(bundle.path), "--json", "--plot", str(logdir / "sim_velocity.png"),
           "--domain-id", env["ROS_DOMAIN_ID"]]
    p = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    lines = p.stdout.strip().splitlines()
    if p.returncode or not lines:
        return {"error": f"wow-orin-demo exited {p.returncode}: {p.stderr.strip()[-300:]}"}
    fig = {k: json.loads(lines[-1])[k] for k in SIM_KEYS}
    if a.profile == "full":
        fig["phases"] = json.loads(lines[-1])["phases"]
    known[key] = fig
    cache.parent.mkdir(parents=True, exist_ok=True)
    cache.write_text(json.dumps(known, indent=1))
    return {**fig, "cached": False}


def main(argv: list[str] | None = None) -> int:
    a = parse(argv)
    from wow_orin_description import load_robot
    from wow_orin_hil.plant_table import TRUE_TABLE, load_table
    from wow_orin_hw.config import ConfigError

    spec = load_robot()
    if a.write_plant_table:
        try:
            load_table(TRUE_TABLE, spec).dump(a.write_plant_table)
        except (OSError, ConfigError) as e:
            print(f"wow-orin-hil: error: {e}", file=sys.stderr)
            return 2
        return 0
    from wow_orin_bringup.demo import DemoError, check_commands, find_bundle, ros_env
    from wow_orin_hil.driver import run_hil
    from wow_orin_policy.bundle import BundleError, load_bundle

    try:
        bundle = load_bundle(find_bundle(a.bundle))
        check_commands(a, bundle)  # the demo's rule: every command inside the trained ranges
        table = load_table(a.plant_table, spec)
    except (BundleError, ConfigError, DemoError, OSError) as e:
        print(f"wow-orin-hil: error: {e}", file=sys.stderr)
        return 2
    env = ros_env(a.domain_id)
    wall0 = time.monotonic()
    code, report = run_hil(a, spec, bundle, table, env)
    if report is None:
        return code or 1
    if not a.no_sim:
        report["sim"] = sim_figures(a, bundle, env, Path(report["logdir"]))
    report["wall_s"] = round(time.monotonic() - wall0, 1)
    if a.json:
        print(json.dumps(report))
    else:
        for k, v in report.items():
            print(f"{k}: {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
