"""Does SERL's answer repeat? The same task and preset over several seeds, each run followed by
its fitness sweep and `serl evaluate`, then the answers side by side (replication.json).

Layout: OUT/seed<k>/ holds one run (evolve, sweep.json, metrics.json); OUT/replication.json
the summary. Each step is skipped when its output exists, so a rerun after a crash resumes
(an interrupted evolution resumes from its checkpoint)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

ANSWERS = ("paper_rule", "history_fit")


def seed_dir(out: Path, seed: int) -> Path:
    return out / f"seed{seed}"


def run_seed(task: str, preset_name: str, seed: int, out: Path, sweep_args: dict | None = None,
             evaluate_args: dict | None = None) -> Path:
    """evolve -> sweep -> evaluate for one seed, each only if its output is missing
    (`sweep_args` / `evaluate_args`: keyword overrides, e.g. a short horizon in tests)."""
    from serl_codesign.evaluate import evaluate
    from serl_codesign.evolve import evolve
    from serl_codesign.presets import get_preset
    from serl_codesign.sweep import sweep

    run = seed_dir(out, seed)
    if not (run / "best_design.json").exists():
        resume = (run / "checkpoint.pt").exists()
        evolve(task, get_preset(preset_name), seed, run, resume=resume, pushes="per_replica")
    if not (run / "sweep.json").exists():
        sweep(run, **(sweep_args or {}))
    if not (run / "metrics.json").exists():
        evaluate(run, **(evaluate_args or {}))
    return run


def _pair(d: dict) -> list[float]:
    return [float(d["thigh_m"]), float(d["shin_m"])]


def _spread(pairs: list[list[float]]) -> dict[str, float]:
    """max - min over the seeds, per leg segment (m)."""
    return {leg: round(max(p[k] for p in pairs) - min(p[k] for p in pairs), 3)
            for k, leg in enumerate(("thigh", "shin"))}


def summarize(out: Path, seeds: Sequence[int]) -> dict:
    """replication.json from the finished seed runs under `out`."""
    answers: dict[str, list[list[float]]] = {a: [] for a in ANSWERS}
    sweeps = []
    for seed in seeds:
        run = seed_dir(out, seed)
        best = json.loads((run / "best_design.json").read_text())
        for a in ANSWERS:
            answers[a].append(_pair(best[a]))
        opt = json.loads((run / "sweep.json").read_text())["grid_optimum"]
        sweeps.append({"seed": seed, "optimum": _pair(opt), "interval": opt["interval_5_95"]})
    hist_intervals = [json.loads((seed_dir(out, s) / "best_design.json").read_text())["history_fit"].get("interval")
                      for s in seeds]
    return {
        "seeds": list(seeds),
        "answers": answers,
        "history_fit_intervals": hist_intervals,
        "spread_m": {a: _spread(answers[a]) for a in ANSWERS},
        "sweeps": sweeps,
        "sweep_spread_m": _spread([s["optimum"] for s in sweeps]),
    }


def replicate(task: str, preset_name: str, seeds: Sequence[int], out: Path, sweep_args: dict | None = None,
              evaluate_args: dict | None = None) -> dict:
    """Run (or resume) every seed, then write OUT/replication.json."""
    out.mkdir(parents=True, exist_ok=True)
    for seed in seeds:
        run_seed(task, preset_name, seed, out, sweep_args, evaluate_args)
    summary = {"task": task, "preset": preset_name, **summarize(out, seeds)}
    (out / "replication.json").write_text(json.dumps(summary, indent=2))
    return summary
