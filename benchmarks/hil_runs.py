"""Repeated `wow-orin-hil` runs (not in the test suite): N in a row with new random power-up
turns each, or the stretch wiring mistakes the motor side cannot see.

    python benchmarks/hil_runs.py --runs 10 --duration 20 --json [--log results/hil/runs.jsonl]
    python benchmarks/hil_runs.py --stretch --duration 20 --json
    python benchmarks/hil_runs.py --faults --duration 3 --json

Each run's report is appended to `--log` (JSON lines); the summary (every run walked, 0
falls, distance >= 90 % and tracking error <= 1.2x the pure-sim run) is printed as JSON.
`--stretch`: the right hip yaw's direction flipped (straight in the power-on pose) and a 7 %
ratio error at the left knee, each on a table written from the true one.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXE = ROOT / "install" / "wow_orin_hil" / "lib" / "wow_orin_hil" / "wow-orin-hil"


def one_run(args: list[str], log: Path | None) -> dict:
    p = subprocess.run([str(EXE), "--json", *args], capture_output=True, text=True, timeout=900)
    lines = [x for x in p.stdout.splitlines() if x.startswith("{")]
    report = json.loads(lines[-1]) if lines else {"outcome": "error", "reason": p.stderr[-400:]}
    if log is not None:
        with log.open("a") as f:
            f.write(json.dumps(report) + "\n")
    return report


def verdict(r: dict) -> dict:
    sim = r.get("sim") or {}
    ok_d = bool(sim.get("distance_m")) and r.get("distance_m", 0) >= 0.9 * sim["distance_m"]
    ok_t = (r.get("tracking_error_mps") is not None and bool(sim.get("tracking_error_mps"))
            and r["tracking_error_mps"] <= 1.2 * sim["tracking_error_mps"])
    return {"outcome": r.get("outcome"), "reason": r.get("reason"), "falls": r.get("falls"),
            "distance_m": r.get("distance_m"), "sim_distance_m": sim.get("distance_m"),
            "tracking_error_mps": r.get("tracking_error_mps"),
            "sim_tracking_error_mps": sim.get("tracking_error_mps"),
            "distance_ok": ok_d, "tracking_ok": ok_t,
            "command_latency_ms": r.get("command_latency_ms"),
            "command_latency_sim_ms": r.get("command_latency_sim_ms"),
            "clock_holds": r.get("clock_holds"),
            "cycles_on_time_fraction": r.get("cycles_on_time_fraction"),
            "watchdog_trips": r.get("watchdog_trips"), "wall_s": r.get("wall_s")}


def stretch_tables(tmp: Path) -> dict[str, Path]:
    sys.path.insert(0, str(ROOT / "src" / "wow_orin_hil"))
    from wow_orin_hil.plant_table import TRUE_TABLE, load_table

    from wow_orin_description import load_robot

    t = load_table(TRUE_TABLE, load_robot())

    def changed(joint: str, **kw) -> object:
        return dataclasses.replace(t, motors=tuple(dataclasses.replace(m, **kw) if m.joint == joint
                                                   else m for m in t.motors))

    yaw = t.motor_for("right_hip_yaw")
    knee = t.motor_for("left_knee")
    out = {"hip_yaw_direction_flipped": changed("right_hip_yaw", direction=-yaw.direction),
           "knee_ratio_plus_7pct": changed("left_knee", ratio=knee.ratio * 1.07)}
    paths = {}
    for name, table in out.items():
        paths[name] = tmp / f"{name}.yaml"
        table.dump(paths[name])
    return paths


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--stretch", action="store_true")
    ap.add_argument("--faults", action="store_true", help="each fault once: measured vs bound")
    ap.add_argument("--log", default=None)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    log = Path(a.log) if a.log else None
    if log:
        log.parent.mkdir(parents=True, exist_ok=True)
    base = ["--duration", str(a.duration)]
    if a.stretch:
        tmp = Path(tempfile.mkdtemp(prefix="hil_stretch."))
        results = {name: verdict(one_run([*base, "--plant-table", str(p)], log))
                   for name, p in stretch_tables(tmp).items()}
        print(json.dumps({"stretch": results}))
        return 0
    if a.faults:
        kinds = ("no_reply", "crc_burst", "overheat", "imu_silent", "policy_killed")
        out = {}
        for k in kinds:
            r = one_run([*base, "--no-sim", "--stand-s", "0.5", "--fault", k], log)
            out[k] = {"outcome": r.get("outcome"), "reason": r.get("reason"),
                      "ended_idle": r.get("ended_idle"), "tracebacks": r.get("tracebacks"),
                      **{f: (r.get("fault") or {}).get(f) for f in
                         ("unit", "measured", "bound", "cycles", "sim_s", "wall_s")}}
        print(json.dumps({"faults": out}))
        return 0
    runs = [verdict(one_run(base, log)) for _ in range(a.runs)]
    summary = {"runs": len(runs), "walked": sum(r["outcome"] == "walked" for r in runs),
               "falls": sum(r["falls"] or 0 for r in runs),
               "distance_ok": sum(r["distance_ok"] for r in runs),
               "tracking_ok": sum(r["tracking_ok"] for r in runs), "each": runs}
    summary["all_walked"] = summary["walked"] == len(runs)
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
