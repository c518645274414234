"""Learning parity of a training change (issue 15): the cpu preset's warm-up, before and after.

`run` trains the warm-up of `serl evolve` (its first warmup_iterations PPO iterations over
random designs, then stops as if killed) with whatever `serl_codesign` is on the path, so
the same command measures an old checkout (its src/ first on PYTHONPATH) and the new one.
`compare` reads the runs' rsl_rl.log (per iteration: mean episode return of the last 100
episodes, collection and learning time) and history.csv (per 10-iteration chunk: mean
accumulated reward of the individuals), prints one JSON object and draws the curves.

    python benchmarks/train_parity.py run --seed 0 --out /tmp/parity/after_s0
    python benchmarks/train_parity.py compare --json --png benchmarks/train_parity.png --reference base \\
        before=DIR0,DIR1 base=DIR0,DIR1 after=DIR0,DIR1
"""

from __future__ import annotations

import argparse
import csv
import gzip
import json
import os
import re
from pathlib import Path

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # before torch starts its threads

_FIELDS = {"Mean reward:": "reward", "Mean episode length:": "episode_length",
           "Collection time:": "collection_s", "Learning time:": "learning_s"}


def run(seed: int, out: Path, preset_name: str = "cpu") -> None:
    from serl_codesign.evolve import evolve
    from serl_codesign.presets import get_preset

    p = get_preset(preset_name)
    chunks = -(-p.warmup_iterations // p.iterations_per_evolution)
    evolve("locomotion", p, seed, out, stop_after_chunks=chunks)


def read_log(path: Path) -> dict[str, list[float]]:
    """Per-iteration values from an rsl_rl console log, in order (or from its .gz beside it)."""
    cols: dict[str, list[float]] = {v: [] for v in _FIELDS.values()}
    path = Path(path)
    text = path.read_text() if path.exists() else gzip.decompress(path.with_suffix(".log.gz").read_bytes()).decode()
    for line in text.splitlines():
        s = line.strip()
        for key, name in _FIELDS.items():
            if s.startswith(key):
                cols[name].append(float(re.sub(r"[^0-9.eE+-]", "", s[len(key):])))
    n = len(cols["learning_s"])
    if len(cols["reward"]) < n:  # the first iterations may end before any episode does
        cols["reward"] = [float("nan")] * (n - len(cols["reward"])) + cols["reward"]
        cols["episode_length"] = [float("nan")] * (n - len(cols["episode_length"])) + cols["episode_length"]
    return cols


def read_history(path: Path) -> list[float]:
    with Path(path).open() as f:
        # the warm-up of an evolve run (the evolution's chunks are the GA's), every chunk of a train run
        return [float(r["mean_reward"]) for r in csv.DictReader(f) if r["phase"] in ("warmup", "train")]


def _mean(x: list[float]) -> float:
    v = [a for a in x if a == a]
    return sum(v) / len(v)


def compare(groups: dict[str, list[Path]], png: Path | None, reference: str | None = None, chunk_iterations: int = 10,
            title: str = "cpu preset warm-up") -> dict:
    res: dict = {}
    curves: dict[str, list[tuple[list[float], list[float]]]] = {}
    for label, dirs in groups.items():
        per_seed = []
        curves[label] = []
        for d in dirs:
            log, hist = read_log(d / "rsl_rl.log"), read_history(d / "history.csv")
            curves[label].append((log["reward"], hist))
            it_s = [c + lt for c, lt in zip(log["collection_s"], log["learning_s"], strict=True)]
            per_seed.append({"run": str(d), "iterations": len(log["reward"]),
                             "mean_reward_over_iterations": round(_mean(log["reward"]), 4),
                             "final_reward_last10": round(_mean(log["reward"][-10:]), 4),
                             "mean_chunk_fitness": round(_mean(hist), 4), "final_chunk_fitness": round(hist[-1], 4),
                             "mean_iteration_s": round(_mean(it_s), 3)})
        m = [s["mean_reward_over_iterations"] for s in per_seed]
        res[label] = {"seeds": per_seed, "mean_reward": round(_mean(m), 4), "seed_spread": round(max(m) - min(m), 4)}
    labels = list(groups)
    ref = reference or labels[0]
    if len(labels) >= 2:  # each group's mean minus the reference's, against the seed spreads
        res["reference"] = ref
        res["difference"] = {k: round(res[k]["mean_reward"] - res[ref]["mean_reward"], 4) for k in labels if k != ref}
        res["max_seed_spread"] = max(res[k]["seed_spread"] for k in labels)
    if png is not None:
        _plot(curves, png, chunk_iterations, title)
    return res


def _plot(curves: dict, png: Path, chunk_iterations: int = 10, title: str = "cpu preset warm-up") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red"]
    for (label, runs), c in zip(curves.items(), colors, strict=False):
        for k, (rew, hist) in enumerate(runs):
            style = "-" if k == 0 else "--"
            ax1.plot(range(len(rew)), rew, style, color=c, lw=1, label=f"{label} seed {k}")
            ax2.plot([chunk_iterations * (i + 1) for i in range(len(hist))], hist, style, marker=".", color=c,
                     label=f"{label} seed {k}")
    ax1.set(xlabel="PPO iteration", ylabel="mean episode return (rsl_rl, last 100 episodes)",
            title=f"{title}: episode return")
    ax2.set(xlabel="PPO iteration", ylabel="mean accumulated reward per individual",
            title=f"per {chunk_iterations}-iteration chunk (GA fitness)")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png, dpi=110)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="the warm-up of serl evolve (cpu preset) into OUT")
    r.add_argument("--seed", type=int, required=True)
    r.add_argument("--out", required=True)
    r.add_argument("--preset", default="cpu", choices=("cpu", "smoke"))
    c = sub.add_parser("compare", help="curves and mean rewards of LABEL=DIR,DIR groups")
    c.add_argument("groups", nargs="+", metavar="LABEL=DIR[,DIR...]")
    c.add_argument("--json", action="store_true", help="print one JSON object (the only output format)")
    c.add_argument("--png", help="write the curves to this PNG")
    c.add_argument("--reference", help="the label the others are compared with (default: the first)")
    c.add_argument("--chunk-iterations", type=int, default=10, help="PPO iterations per chunk (the plot's x axis)")
    c.add_argument("--title", default="cpu preset warm-up", help="the plot's title")
    a = p.parse_args(argv)
    if a.cmd == "run":
        run(a.seed, Path(a.out), a.preset)
        return 0
    groups = {}
    for g in a.groups:
        label, _, dirs = g.partition("=")
        if not dirs:
            p.error(f"expected LABEL=DIR[,DIR...], got {g[:80]!r}")
        groups[label] = [Path(d) for d in dirs.split(",")]
    if a.reference is not None and a.reference not in groups:
        p.error(f"--reference {a.reference[:40]!r} is not one of the labels {sorted(groups)}")
    print(json.dumps(compare(groups, Path(a.png) if a.png else None, a.reference, a.chunk_iterations, a.title)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
