"""The figure for results/README.md's "Against the paper" table: per task and seed, the
speed, COT and Froude number from each run's metrics.json (serl evaluate) beside the paper's
values. Run from the repository root: python results/paper_claims.py"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ROOT = Path(__file__).resolve().parent
SEEDS = (0, 1, 2)
PAPER = {"max_velocity_mps": 2.1, "cot": 0.407, "froude_reported": 0.75, "froude_from_table": 0.64}


def metrics(task: str) -> list[dict]:
    return [json.loads((ROOT / task / f"seed{s}" / "metrics.json").read_text()) for s in SEEDS]


def main() -> Path:
    loco, mv = metrics("locomotion"), metrics("max_velocity")
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2), constrained_layout=True)
    x = range(len(SEEDS))
    labels = [f"seed {s}" for s in SEEDS]
    ax = axes[0]
    ax.bar(x, [m["max_velocity_mps"] for m in mv], color="tab:orange")
    ax.axhline(PAPER["max_velocity_mps"], color="k", ls="--", label="paper 2.1 m/s")
    ax.set_title("max velocity (max_velocity task, 20 s)")
    ax.set_ylabel("speed along the heading [m/s]")
    ax = axes[1]
    w = 0.38
    ax.bar([i - w / 2 for i in x], [m["cot"] for m in loco], w, label="walking at 0.5 m/s (locomotion)")
    ax.bar([i + w / 2 for i in x], [m["cot"] for m in mv], w, label="running (max_velocity)", color="tab:orange")
    ax.axhline(PAPER["cot"], color="k", ls="--", label="paper 0.407")
    ax.set_title("cost of transport, sum |tau qd| / (m g v)")
    ax = axes[2]
    ax.bar(x, [m["froude"] for m in mv], color="tab:orange")
    ax.axhline(PAPER["froude_reported"], color="k", ls="--", label="paper, reported 0.75")
    ax.axhline(PAPER["froude_from_table"], color="grey", ls=":", label="paper's 2.1 m/s and 0.7 m: 0.64")
    ax.set_title("Froude number v² / (g (thigh + shin))")
    for ax in axes:
        ax.set_xticks(list(x), labels)
        ax.legend(fontsize="small", loc="lower right")
    out = ROOT / "paper_claims.png"
    fig.savefig(out, dpi=110)
    return out


if __name__ == "__main__":
    print(main())
