"""The bundle's student in the sim's engine with its command acting late: falls, distance and
tracking error over the demo's short profile for each actuation delay (not in the test suite).

The pure-sim demo (lockstep) applies a command from the plant time it was computed at; a
hardware path adds delay. This runs the same student, observation and targets as
policy_node (one student per robot: it keeps its GRU state at batch 1), the engine stepped
per hardware period (5 ms), each command acting `delay` after the tick it was computed at,
each robot starting from the home pose with its joints perturbed by a few mrad (its own
seed). The figures are the demo's (`wow_orin_bringup.demo.metrics`).

    python benchmarks/policy_latency.py --delays-ms 0,5,10,15,20 --robots 4 --json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import threading
from types import SimpleNamespace

import numpy as np
import torch

from wow_orin_bringup.demo import find_bundle, metrics
from wow_orin_bringup.profiles import short
from wow_orin_description import load_robot
from wow_orin_policy import observation as obs_lib
from wow_orin_policy.bundle import load_bundle
from wow_orin_policy.networks import ACTION_DIM
from wow_orin_sim.config import EngineConfig
from wow_orin_sim.engine import BatchedEngine

PERTURB_RAD = 0.005


def run(delays_ms: list[float], robots: int, duration: float, speed: float, yaw_rate: float,
        bundle_dir: str | None) -> list[dict]:
    spec = load_robot()
    hw_dt = spec.timing.physics_dt_s
    cases = [(d, k) for d in delays_ms for k in range(robots)]
    n = len(cases)
    bundles = [load_bundle(find_bundle(bundle_dir)) for _ in range(n)]  # one GRU state each
    b = bundles[0]
    every = round(b.control_dt / hw_dt)
    lag = [round(d * 1e-3 / hw_dt) for d, _ in cases]
    cfg = EngineConfig(physics_dt=hw_dt, control_dt=hw_dt, n_threads=1)
    eng = BatchedEngine(np.tile([b.thigh, b.shin], (n, 1)), cfg, seed=0)
    eng.reset(np.arange(n))
    nq = eng.models[0].nq
    qpos = eng.get_state()[:, 1:1 + nq].copy()
    for i, (_d, k) in enumerate(cases):
        m = eng.models[i]
        rng = np.random.default_rng(k)
        for name in spec.joint_names:
            qpos[i, m.jnt_qposadr[m.joint(name).id]] += rng.uniform(-PERTURB_RAD, PERTURB_RAD)
    eng.reset(np.arange(n), qpos=qpos)
    prof = short(duration, speed, yaw_rate)
    recs = [SimpleNamespace(lock=threading.Lock(), odom=[], cmd=[], power=[], estimate={}, truth={},
                            profile=prof) for _ in range(n)]
    last_action = np.zeros((n, ACTION_DIM))
    applied = np.tile(b.default_pose, (n, 1))
    pending: list[list[tuple[int, np.ndarray]]] = [[] for _ in range(n)]
    r = eng.read()
    for step in range(round(duration / hw_dt)):
        t = step * hw_dt
        vx, vy, wz = prof.command(t)
        if step % every == 0:
            phase = np.full(n, (t / b.observation.gait_period_s) % 1.0)
            o = obs_lib.from_readouts(b.observation, r, np.tile([vx, vy, wz], (n, 1)), b.default_pose,
                                      last_action, phase)
            with torch.no_grad():
                for i in range(n):
                    y = bundles[i].student(torch.from_numpy(o[i:i + 1])).numpy()[0].astype(np.float64)
                    last_action[i] = np.clip(y[:ACTION_DIM], -b.action_clip, b.action_clip)
                    pending[i].append((step + lag[i], b.targets(last_action[i])))
        for i in range(n):
            while pending[i] and pending[i][0][0] <= step:
                applied[i] = pending[i].pop(0)[1]
        r = eng.step(applied)
        for i, rec in enumerate(recs):
            q = r.base_quat[i]
            gz = -(1 - 2 * (q[1] ** 2 + q[2] ** 2))
            v = r.base_lin_vel_body[i]
            rec.odom.append((t + hw_dt, *r.base_pos[i], gz, v[0], v[1], r.base_ang_vel_body[i, 2]))
            rec.cmd.append((t, vx, wz, vy))
            rec.power.append((t, float(np.abs(r.joint_power[i]).sum())))
    eng.close()
    os.environ.setdefault("ROS_DOMAIN_ID", "0")  # metrics reports it; no node runs here
    mass = spec.masses.total(b.thigh, b.shin)
    out = []
    for (d, k), rec in zip(cases, recs, strict=True):
        fig = metrics(rec, mass, settle_s=min(1.5, 0.1 * duration))
        out.append({"delay_ms": d, "robot": k, "falls": fig["falls"], "distance_m": round(fig["distance_m"], 3),
                    "tracking_error_mps": round(fig["tracking_error_mps"], 4)})
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--delays-ms", default="0,5,10,15,20", help="comma-separated, multiples of 5 ms")
    ap.add_argument("--robots", type=int, default=4, help="perturbed starts per delay")
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--speed", type=float, default=0.4)
    ap.add_argument("--yaw-rate", type=float, default=0.3)
    ap.add_argument("--bundle", default=None)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    torch.set_num_threads(1)
    delays = [float(x) for x in a.delays_ms.split(",")]
    each = run(delays, a.robots, a.duration, a.speed, a.yaw_rate, a.bundle)
    summary = {str(d): {"falls": sum(e["falls"] for e in each if e["delay_ms"] == d),
                        "robots": a.robots,
                        "distance_m": [e["distance_m"] for e in each if e["delay_ms"] == d],
                        "tracking_error_mps": [e["tracking_error_mps"] for e in each if e["delay_ms"] == d]}
               for d in delays}
    out = {"duration_s": a.duration, "by_delay_ms": summary}
    print(json.dumps(out) if a.json else "\n".join(f"{k}: {v}" for k, v in summary.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
