"""HIL command latency and bus-cycle timing on this machine, from one `wow-orin-hil` run.

Command latency: from the plant's /clock tick at which policy_node computed a command (the
command's stamp) to the first A1 packet at the emulated motor that carries its target (wall
time; the policy's timer, DDS twice, hw_node's next bus cycle and the bus), and in plant
time (the clock waits for it at each tick: `clock_holds`). On-time fraction: plant steps
within 1.5 hardware periods (7.5 ms) of wall time of the previous one.

    python benchmarks/hil_latency.py --json [--duration 10]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXE = ROOT / "install" / "wow_orin_hil" / "lib" / "wow_orin_hil" / "wow-orin-hil"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    p = subprocess.run([str(EXE), "--json", "--no-sim", "--duration", str(a.duration)],
                       capture_output=True, text=True, timeout=900)
    lines = [x for x in p.stdout.splitlines() if x.startswith("{")]
    if not lines:
        print(json.dumps({"error": p.stderr[-400:]}))
        return 1
    r = json.loads(lines[-1])
    out = {"outcome": r["outcome"], "command_latency_ms": r["command_latency_ms"],
           "command_latency_sim_ms": r["command_latency_sim_ms"], "clock_holds": r["clock_holds"],
           "cycles_on_time_fraction": r["cycles_on_time_fraction"],
           "plant_step_ms_mean": r["plant_step_ms_mean"], "watchdog_trips": r["watchdog_trips"],
           "sim_time_s": r["sim_time_s"], "load_average_1min": os.getloadavg()[0],
           "duration_s": a.duration}
    print(json.dumps(out) if a.json else "\n".join(f"{k}: {v}" for k, v in out.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
