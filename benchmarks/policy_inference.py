"""Policy runtime cost on this CPU: the student's latency at batch 1 and the node's memory.

Latency: the student of a bundle (`--bundle`, default: a freshly written bundle with a
randomly initialised student of the default size) as the policy node runs it, the runtime's
own DeployableStudent built from policy.yaml's layout with student.safetensors' weights; one
thread, `--steps` calls under torch.no_grad() after a warm-up; median and p99 in ms (target
< 1 ms median). Also the time load_bundle takes, and the time it takes to refuse hostile
policy.yaml files (a YAML alias bomb; nesting and many keys up to the file-size cap;
target < 1000 ms each).
Memory: the installed policy_node started as a subprocess with that bundle; its resident set
size (psutil) once it runs (target < 500 MB, to fit beside everything else on an 8 GB Jetson).

    python benchmarks/policy_inference.py --json [--bundle DIR] [--steps 2000]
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

import numpy as np
import psutil
import torch

ROOT = Path(__file__).resolve().parents[1]
NODE = ROOT / "install/wow_orin_policy/lib/wow_orin_policy/policy_node"


def default_bundle(out: Path) -> Path:
    """A bundle around a random student with the sizes the lead's distillation uses by default."""
    from wow_orin_policy.bundle import write_bundle
    from wow_orin_policy.networks import DeployableStudent
    from wow_orin_policy.observation import OBS_DIM, ObservationConfig

    torch.manual_seed(0)
    student = DeployableStudent(OBS_DIM, [256, 128], 256, [256, 128])
    teacher = out.parent / "teacher.pt"
    torch.save({"actor_state_dict": {}, "critic_state_dict": {}}, teacher)
    return write_bundle(out, 0.31, 0.36, "locomotion", 0, student, teacher, 0.25, 5.0, 0.02,
                        ObservationConfig(), {})


def latency(bundle: Path, steps: int) -> dict:
    from wow_orin_policy.bundle import load_bundle

    torch.set_num_threads(1)
    t0 = time.perf_counter()
    student = load_bundle(bundle).student
    load_ms = 1e3 * (time.perf_counter() - t0)
    rng = np.random.default_rng(0)
    xs = [torch.from_numpy(rng.normal(0, 1, (1, 38)).astype(np.float32)) for _ in range(steps)]
    times = []
    with torch.no_grad():
        for x in xs[:100]:
            student(x)
        for x in xs:
            t0 = time.perf_counter()
            student(x)
            times.append(time.perf_counter() - t0)
    ms = np.array(times) * 1e3
    return {"median_ms": float(np.median(ms)), "p99_ms": float(np.percentile(ms, 99)), "steps": steps,
            "load_ms": load_ms}


def hostile_ms(bundle: Path, tmp: Path) -> dict:
    """Milliseconds until load_bundle refuses each hostile policy.yaml (a copy of `bundle`)."""
    import shutil

    from wow_orin_policy.bundle import MAX_POLICY_BYTES, BundleError, load_bundle

    bomb = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{chr(98 + i)}: &{chr(98 + i)} [" + ", ".join([f"*{chr(97 + i)}"] * 9) + "]\n" for i in range(8))
    keys = "".join(f"k{i}: 1\n" for i in range(MAX_POLICY_BYTES // 8))[:MAX_POLICY_BYTES]
    cases = {"alias_bomb": bomb + "joint_names: *i\n", "deep_nesting": "x: " + "[" * (MAX_POLICY_BYTES - 3),
             "many_keys": keys[:keys.rindex("\n") + 1], "over_the_cap": "x: " + "[" * 10_000_000}
    out = {}
    for name, text in cases.items():
        b = tmp / f"hostile_{name}"
        shutil.copytree(bundle, b)
        (b / "policy.yaml").write_text(text)
        t0 = time.perf_counter()
        try:
            load_bundle(b)
            out[name] = None  # loaded: a failure of the check
        except BundleError:
            out[name] = 1e3 * (time.perf_counter() - t0)
    return out


def node_rss(bundle: Path, settle_s: float = 8.0) -> dict:
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["ROS_DOMAIN_ID"] = env.get("BENCH_DOMAIN_ID", "91")
    proc = subprocess.Popen([str(NODE), "--ros-args", "-p", f"bundle:={bundle}"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        p = psutil.Process(proc.pid)
        deadline = time.monotonic() + 60
        line = ""
        while "policy: bundle" not in line:  # the node logs this once the bundle is loaded
            line = proc.stdout.readline()
            if not line and proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"policy_node did not start (rc {proc.poll()})")
        time.sleep(settle_s)
        rss = max(p.memory_info().rss, *(c.memory_info().rss for c in p.children(recursive=True)), 0)
        return {"rss_mb": rss / 2**20}
    finally:
        proc.send_signal(2)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bundle", type=Path)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        bundle = a.bundle or default_bundle(Path(tmp) / "bundle")
        out = {"bundle": str(a.bundle) if a.bundle else "random student 256/256/256-128",
               **latency(bundle, a.steps), "hostile_ms": hostile_ms(bundle, Path(tmp)), **node_rss(bundle)}
    out["latency_ok"] = out["median_ms"] < 1.0
    out["hostile_ok"] = all(v is not None and v < 1000.0 for v in out["hostile_ms"].values())
    out["memory_ok"] = out["rss_mb"] < 500.0
    if a.json:
        print(json.dumps(out))
    else:
        for k, v in out.items():
            print(f"{k}: {v:.3f}" if isinstance(v, float) else f"{k}: {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
