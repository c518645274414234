"""Batched-engine throughput against the raw `mujoco.rollout` bound, and the sim node's
real-time factor (issue 3).

For N in {1, 64, 256} robots of mixed designs: control steps per second of
`BatchedEngine.step` (+ its readouts) and of a bare `mujoco.rollout` of the same models,
substeps and threads (no readouts), measured interleaved (bound, engine, bound, ...) and
best of several rounds, because the machine is shared. Then the installed `sim_node`
free-running (`real_time_factor:=0`) and at 1.0, its factor measured over wall time from
the sim time it reports on /diagnostics.

    python benchmarks/sim_throughput.py --json
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
import zlib
from pathlib import Path

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import numpy as np  # noqa: E402
from mujoco import rollout  # noqa: E402

from wow_orin_description import load_robot  # noqa: E402
from wow_orin_sim.config import EngineConfig  # noqa: E402
from wow_orin_sim.engine import CONTROL_SPEC, BatchedEngine  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def mixed_designs(n: int, seed: int = 0) -> np.ndarray:
    """n designs drawn from the 0.01 m grid (the SERL population's kind of batch)."""
    grid = np.array(load_robot().design_space.grid())
    return np.random.default_rng(seed).choice(grid, size=(n, 2))


def _batch(fn, m: int) -> tuple[float, float]:
    """Wall and process-CPU seconds of m calls of fn."""
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(m):
        fn()
    return time.perf_counter() - t0, time.process_time() - c0


def engine_vs_bound(n: int, rounds: int, min_time: float) -> dict:
    eng = BatchedEngine(mixed_designs(n), EngineConfig(), seed=0)
    targets = eng.default_pose.copy()
    pool = rollout.Rollout(nthread=eng.n_threads)
    datas = eng._datas
    k = eng.decimation
    ctrl = eng._ctrl.copy()
    ctrl[:, :, :eng.nu] = targets[:, None, :]
    state = eng.get_state()
    out = np.zeros((n, k, eng.nstate))
    warm = np.zeros((n, eng.models[0].nv))  # the engine's (deterministic) zero warm start

    def bound() -> None:
        pool.rollout(eng.models, datas, state, ctrl, control_spec=CONTROL_SPEC, skip_checks=True,
                     nstep=k, initial_warmstart=warm, state=out)
        state[:] = out[:, -1]

    def engine() -> None:
        eng.step(targets)
        eng.read()

    # Interleaved short batches (~20 ms): bound, engine, bound, ... The fastest batch of
    # each is the one least disturbed by the other jobs on this shared machine.
    m = max(1, round(0.02 / _batch(bound, 3)[0] * 3))
    b = np.array([_batch(bound, m) for _ in range(2)])  # warm-up
    b, e = [], []
    t_end = time.perf_counter() + rounds * min_time
    while time.perf_counter() < t_end or len(b) < 5:
        state[:] = eng.get_state()  # the bound follows the engine's own trajectory
        b.append(_batch(bound, m))
        e.append(_batch(engine, m))
    eng.close()
    b, e = np.array(b), np.array(e)
    best_b = m * n / b.min(axis=0)  # robot control steps per second
    best_e = m * n / e.min(axis=0)
    paired = float(np.median(b[:, 0] / e[:, 0]))  # neighbours share the machine's load
    return {"n_robots": n, "steps_per_s": round(best_e[0], 1), "bound_steps_per_s": round(best_b[0], 1),
            "ratio": round(best_e[0] / best_b[0], 4), "ratio_cpu_time": round(best_e[1] / best_b[1], 4),
            "ratio_paired_median": round(paired, 4),
            "threads": eng.n_threads, "substeps": k,
            "batches": len(b), "calls_per_batch": m}


def node_rtf(rtf: float, window_s: float, warmup_s: float) -> float:
    """Achieved real-time factor of the installed sim_node: sim time advanced / wall time,
    from the sim time the node reports on /diagnostics (a light 2 Hz subscription)."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(150 + zlib.crc32(f"rtf{rtf}".encode()) % 50)
    exe = ROOT / "install" / "wow_orin_sim" / "lib" / "wow_orin_sim" / "sim_node"
    proc = subprocess.Popen([str(exe), "--ros-args", "-p", f"real_time_factor:={rtf}"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(env["ROS_DOMAIN_ID"]))
    node = Node("sim_throughput_probe", context=ctx)
    samples: list[tuple[float, float]] = []

    def on_diag(m: DiagnosticArray) -> None:
        v = {kv.key: kv.value for kv in m.status[0].values}
        samples.append((time.monotonic(), float(v["sim_time_s"])))

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    try:
        t_end = None
        while True:
            executor.spin_once(timeout_sec=0.1)
            if samples and t_end is None:
                t_end = samples[0][0] + warmup_s + window_s
            if t_end is not None and time.monotonic() > t_end:
                break
            if proc.poll() is not None:
                raise RuntimeError("sim_node exited")
        t0 = samples[0][0] + warmup_s
        window = [s for s in samples if s[0] >= t0]
        (w0, s0), (w1, s1) = window[0], window[-1]
        return (s1 - s0) / (w1 - w0)
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        proc.send_signal(2)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--rounds", type=int, default=12, help="measurement length in units of --min-time")
    p.add_argument("--min-time", type=float, default=0.25, help="seconds per measurement")
    p.add_argument("--sizes", type=int, nargs="+", default=[1, 64, 256])
    p.add_argument("--no-node", action="store_true", help="skip the sim_node measurements")
    a = p.parse_args(argv)
    results = [engine_vs_bound(n, a.rounds, a.min_time) for n in a.sizes]
    out: dict = {"results": results}
    if not a.no_node:
        out["node_free_run_rtf"] = round(node_rtf(0.0, window_s=5.0, warmup_s=1.0), 2)
        out["node_rtf_at_1"] = round(node_rtf(1.0, window_s=10.0, warmup_s=1.0), 4)
    out["cpu_count"] = os.cpu_count()
    out["load_avg_1min"] = round(os.getloadavg()[0], 2)
    if a.json:
        print(json.dumps(out))
    else:
        for r in results:
            print(f"N={r['n_robots']:4d}: engine {r['steps_per_s']:10.1f} steps/s, bound "
                  f"{r['bound_steps_per_s']:10.1f}, ratio {r['ratio']:.3f}")
        for key in ("node_free_run_rtf", "node_rtf_at_1"):
            if key in out:
                print(f"{key}: {out[key]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
