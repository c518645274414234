"""Wall time of each node executable's `--help` (the installed one, as `ros2 run` runs it):
the parameter table is answered before torch, MuJoCo or rclpy load. Prints one JSON object.

    python benchmarks/node_help.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NODES = [("wow_orin_sim", "sim_node"), ("wow_orin_policy", "policy_node"), ("wow_orin_hw", "hw_node"),
         ("wow_orin_hw", "imu_node"), ("wow_orin_hil", "hil_plant")]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", action="store_true", help="(the output is always JSON)")
    args = ap.parse_args()
    out = {}
    for pkg, exe in NODES:
        path = ROOT / "install" / pkg / "lib" / pkg / exe
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            subprocess.run([str(path), "--help"], capture_output=True, check=True)
            times.append(time.perf_counter() - t0)
        out[exe] = {"median_s": round(statistics.median(times), 3), "max_s": round(max(times), 3)}
    print(json.dumps({"benchmark": "node_help", "target_s": 1.0, "nodes": out}))


if __name__ == "__main__":
    main()
