"""Where the test suite's wall time goes: seconds per test file and the slowest tests, as JSON.

The suite's budget is 15 minutes on the 2-core machine. This runs the README's test command
with pytest's `--durations=0` (every test's setup, call and teardown), or reads the output of
such a run (`--from-log`), and sums the seconds per file, so the files worth shortening are
named by measurement.

    python benchmarks/suite_time.py --json                 # runs bash scripts/test.sh (minutes)
    python benchmarks/suite_time.py --json --from-log LOG  # a saved `pytest --durations=N` output
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import platform
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ROW = re.compile(r"^([\d.]+)s (setup|call|teardown)\s+(\S+)", re.M)
TOTAL = re.compile(r"(\d+) passed.* in ([\d.]+)s")


def cpu_name() -> str:
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return platform.processor() or "unknown"


def summarize(text: str, top: int) -> dict:
    """Per-file seconds (the listed phases summed) and the `top` slowest phases."""
    rows = [(float(t), phase, node) for t, phase, node in ROW.findall(text)]
    per_file: collections.Counter[str] = collections.Counter()
    for t, _phase, node in rows:
        per_file[node.split("::")[0]] += t
    total = TOTAL.search(text)
    return {
        "cpu": cpu_name(), "cores": os.cpu_count(),
        "suite_wall_s": float(total.group(2)) if total else None,
        "passed": int(total.group(1)) if total else None,
        "listed_s": round(sum(t for t, _, _ in rows), 1),
        "per_file_s": {f: round(t, 1) for f, t in per_file.most_common()},
        "slowest": [{"s": t, "phase": phase, "test": node} for t, phase, node in sorted(rows, reverse=True)[:top]],
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print JSON (the only output format)")
    ap.add_argument("--from-log", type=Path, help="the output of a `pytest --durations=N` run")
    ap.add_argument("--top", type=int, default=30, help="slowest tests listed")
    a = ap.parse_args()
    if a.from_log is not None:
        text = a.from_log.read_text(errors="replace")
    else:
        p = subprocess.run(["bash", "scripts/test.sh", "--durations=0"], cwd=ROOT, capture_output=True, text=True)
        text = p.stdout + p.stderr
        if p.returncode != 0:
            print(text[-4000:], file=sys.stderr)
    print(json.dumps(summarize(text, a.top), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
