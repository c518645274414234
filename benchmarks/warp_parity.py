"""The Warp backend against the MuJoCo backend (serl_codesign.backend_parity): per design the
open-loop window errors (joint positions, base position and orientation over 0.2 s) and the
2 s closed-loop rollout's mean reward per step and fall rate under the committed teacher, with
and without domain randomisation, and `ok` when all are within the stated tolerances.

    python benchmarks/warp_parity.py --json [--replicas 8] [--device cpu] [--run results/locomotion_cpu]
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # before torch starts its threads

import torch  # noqa: E402

from serl_codesign.backend_parity import parity  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run", default=str(ROOT / "results" / "locomotion_cpu"), help="the teacher's run directory")
    p.add_argument("--replicas", type=int, default=8, help="robots per design and condition")
    p.add_argument("--device", choices=("cpu", "cuda"), default="cpu", help="where the Warp backend runs")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    a = p.parse_args(argv)
    torch.set_num_threads(2)
    result = parity(Path(a.run), replicas=a.replicas, device=a.device)
    print(json.dumps(result) if a.json else json.dumps(result, indent=2))
    return 0 if result["ok"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
