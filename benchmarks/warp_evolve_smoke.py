"""`serl evolve --backend warp --preset smoke` end to end on Warp's CPU device (too long for the
suite): the CLI in a subprocess into a temporary run directory, timed, with the MuJoCo backend's
same run beside it for scale.

    python benchmarks/warp_evolve_smoke.py --json [--device cpu] [--backends warp,mujoco]

wall_s: the whole command (imports, Warp's kernel loading, the model and graph, plots);
chunks_wall_s: the run's own training time (best_design.json's wall_time_s).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def evolve_once(backend: str, device: str, out: Path) -> dict:
    cmd = ["serl", "evolve", "--preset", "smoke", "--backend", backend]
    if backend == "warp":
        cmd += ["--device", device]
    t0 = time.perf_counter()
    proc = subprocess.run([*cmd, "--out", str(out)], capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    result = {"backend": backend, "device": device if backend == "warp" else "cpu", "command": " ".join(cmd),
              "returncode": proc.returncode, "wall_s": round(wall, 1)}
    if proc.returncode != 0:
        return {**result, "stderr_tail": proc.stderr[-2000:]}
    best = json.loads((out / "best_design.json").read_text())
    overflow = "overflow" in (proc.stdout + proc.stderr).lower()
    return {**result, "chunks_wall_s": best["wall_time_s"], "env_steps": best["env_steps"],
            "best_design": [best["thigh_m"], best["shin_m"]], "overflow_warning": overflow}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", choices=("cpu", "cuda"), default="cpu", help="where the Warp backend runs")
    p.add_argument("--backends", default="warp,mujoco", help="comma-separated backends, run one after the other")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    a = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        runs = [evolve_once(b, a.device, Path(tmp) / b) for b in a.backends.split(",")]
    out = {"runs": runs, "ok": all(r["returncode"] == 0 and not r.get("overflow_warning") for r in runs),
           "load_avg_1min": round(os.getloadavg()[0], 2), "cpus": os.cpu_count()}
    print(json.dumps(out) if a.json else json.dumps(out, indent=2))
    return 0 if out["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
