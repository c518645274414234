"""Does SERL's answer repeat? The same task and preset over several seeds, each run followed by
its fitness sweep and `serl evaluate`, then the answers side by side (replication.json).

Layout: OUT/seed<k>/ holds one run (evolve, sweep.json, metrics.json); OUT/replication.json
the summary. Each step is skipped when its output exists, so a rerun after a crash resumes
(an interrupted evolution resumes from its checkpoint)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from serl_codesign.jobs import Job, run_jobs

ANSWERS = ("paper_rule", "history_fit")


def seed_dir(out: Path, seed: int) -> Path:
    return out / f"seed{seed}"


def evolve_seed(task: str, preset_name: str, seed: int, out: str, evolutions: int | None = None,
                pushes: str = "per_replica") -> dict:
    """One seed's `serl evolve` into OUT/seed<k>/, resuming its checkpoint if one exists."""
    import dataclasses

    from serl_codesign.evolve import evolve
    from serl_codesign.presets import get_preset

    preset = get_preset(preset_name)
    if evolutions is not None:
        preset = dataclasses.replace(preset, num_evolutions=evolutions)
    run = seed_dir(Path(out), seed)
    return evolve(task, preset, seed, run, resume=(run / "checkpoint.pt").exists(), pushes=pushes)


def evolve_jobs(task: str, preset_name: str, seeds: Sequence[int], out: Path, evolutions: int | None = None,
                pushes: str = "per_replica", cpus_per_job: float = 1.0) -> list[Job]:
    """One Ray job per seed; its result is the run's best_design.json."""
    return [Job(name=f"{task}/seed{s}", func="serl_codesign.replication:evolve_seed",
                kwargs={"task": task, "preset_name": preset_name, "seed": s, "out": str(out),
                        "evolutions": evolutions, "pushes": pushes},
                result=seed_dir(out, s) / "best_design.json", num_cpus=cpus_per_job, memory_gb=3.0)
            for s in seeds]


def run_seed(task: str, preset_name: str, seed: int, out: str, sweep_args: dict | None = None,
             evaluate_args: dict | None = None) -> str:
    """evolve -> sweep -> evaluate for one seed, each only if its output is missing
    (`sweep_args` / `evaluate_args`: keyword overrides, e.g. a short horizon in tests)."""
    from serl_codesign.evaluate import evaluate
    from serl_codesign.sweep import sweep

    run = seed_dir(Path(out), seed)
    if not (run / "best_design.json").exists():
        evolve_seed(task, preset_name, seed, out)
    if not (run / "sweep.json").exists():
        sweep(run, **(sweep_args or {}))
    if not (run / "metrics.json").exists():
        evaluate(run, **(evaluate_args or {}))
    return str(run)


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
              evaluate_args: dict | None = None, address: str | None = None, ray: bool = False,
              cpus_per_job: float = 1.0) -> dict:
    """Run (or resume) every seed, then write OUT/replication.json. With `address` (or
    `ray`) each seed is one Ray job; otherwise they run here one after another."""
    out.mkdir(parents=True, exist_ok=True)
    if address or ray:
        jobs = [Job(name=f"{task}/seed{s}", func="serl_codesign.replication:run_seed",
                    kwargs={"task": task, "preset_name": preset_name, "seed": s, "out": str(out),
                            "sweep_args": sweep_args, "evaluate_args": evaluate_args},
                    result=seed_dir(out, s) / "metrics.json", num_cpus=cpus_per_job, memory_gb=4.0) for s in seeds]
        run_jobs(jobs, address=address)
    else:
        for seed in seeds:
            run_seed(task, preset_name, seed, str(out), sweep_args, evaluate_args)
    summary = {"task": task, "preset": preset_name, **summarize(out, seeds)}
    (out / "replication.json").write_text(json.dumps(summary, indent=2))
    return summary
