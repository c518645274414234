#!/usr/bin/env python3
"""hw_loop: cost of the A1 driver itself, against the wire time it has to fit in.

1. Codec: MotorCommand.pack and MotorFeedback.unpack per second (single thread).
2. Cycle: the 9-motor driver (3 pty buses, one thread each, as on the robot) against the
   a1_emulator in a separate process. The driver's own time per cycle is the CPU time of
   the bus threads (encode, write, read, decode, counters; blocking waits excluded, since a
   blocked thread uses no CPU) plus the main thread's joint <-> rotor bookkeeping. It is
   compared with the cycle's wire time at 4.8 Mbaud: 3 motors x (34 + 78) bytes x 10 bits
   per bus (buses run in parallel) = 3 x 233 us.

Usage: python benchmarks/hw_loop.py [--json] [--cycles N]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import select
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from wow_orin_hw.a1_protocol import COMMAND_SIZE, FEEDBACK_SIZE, MODE_FOC, MotorCommand, MotorFeedback
from wow_orin_hw.config import load_bus_map
from wow_orin_hw.driver import A1Driver

BAUD = 4_800_000
MOTORS_PER_BUS = 3
WIRE_PER_MOTOR_S = (COMMAND_SIZE + FEEDBACK_SIZE) * 10 / BAUD  # 8N1: 10 bits a byte
CYCLE_WIRE_S = MOTORS_PER_BUS * WIRE_PER_MOTOR_S


def bench_codec(n: int) -> dict[str, float]:
    cmd = MotorCommand(1, MODE_FOC, 1.5, -3.25, 2.0, 0.1, 3.0)
    reply = MotorFeedback.build(1, tau=1.25, dq=-3.5, q=2.0)
    best_pack = best_unpack = float("inf")
    for _ in range(3):  # best of 3: the machine is shared
        t0 = time.perf_counter()
        for _ in range(n):
            cmd.pack()
        t1 = time.perf_counter()
        for _ in range(n):
            MotorFeedback.unpack(reply)
        t2 = time.perf_counter()
        best_pack, best_unpack = min(best_pack, t1 - t0), min(best_unpack, t2 - t1)
    return {"pack_per_s": n / best_pack, "unpack_per_s": n / best_unpack,
            "packets_per_s": 2 * n / (best_pack + best_unpack),
            "pack_us": best_pack / n * 1e6, "unpack_us": best_unpack / n * 1e6}


def io_floor(driver: A1Driver, n: int) -> float:
    """Median thread CPU time of the three syscalls of one exchange (write, poll, read)."""
    fd = driver.transports[0].fileno()
    packet = MotorCommand(0, MODE_FOC).pack()
    poller = select.poll()
    poller.register(fd, select.POLLIN)
    times = []
    for _ in range(n):
        t0 = time.thread_time()
        os.write(fd, packet)
        got = 0
        while got < FEEDBACK_SIZE and poller.poll(50):
            got += len(os.read(fd, 4096))
        times.append(time.thread_time() - t0)
    return statistics.median(times)


def bench_cycle(cycles: int) -> dict[str, float]:
    tmp = Path(tempfile.mkdtemp(prefix="hw_loop_"))
    host_map = tmp / "host.yaml"
    emu = subprocess.Popen([sys.executable, "-m", "wow_orin_hw.emulator", "--frozen",
                            "--write-bus-config", str(host_map)],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        end = time.monotonic() + 60
        while not host_map.exists():
            if time.monotonic() > end or emu.poll() is not None:
                raise RuntimeError("a1_emulator did not start")
            time.sleep(0.05)
        raw = load_bus_map(host_map)
        driver = A1Driver(raw)
        n = driver.spec.num_joints
        q, dq, tau = [0.1] * n, [0.2] * n, [0.5] * n
        kp = [j.kp for j in driver.spec.joints]
        kd = [j.kd for j in driver.spec.joints]
        for _ in range(200):  # warm-up
            driver.cycle(MODE_FOC, q, dq, tau, kp, kd)
        cpu, wall, failed = [], [], 0
        for _ in range(cycles):
            r = driver.cycle(MODE_FOC, q, dq, tau, kp, kd)
            cpu.append(r.cpu_s)
            wall.append(r.wall_s)
            failed += sum(fb is None for fb in r.feedback)
        floor = io_floor(driver, cycles)
        driver.close()
    finally:
        emu.terminate()
        emu.wait(timeout=10)
    cpu.sort()
    med = statistics.median(cpu)
    return {
        "cycles": cycles,
        "failed_exchanges": failed,
        "driver_cpu_per_cycle_us_median": med * 1e6,
        "driver_cpu_per_cycle_us_mean": statistics.fmean(cpu) * 1e6,
        "driver_cpu_per_cycle_us_p90": cpu[int(0.9 * len(cpu))] * 1e6,
        "driver_cpu_per_motor_us_median": med / n * 1e6,
        "cycle_wire_time_us": CYCLE_WIRE_S * 1e6,
        "fraction_of_wire_time_median": med / CYCLE_WIRE_S,
        "fraction_of_wire_time_mean": statistics.fmean(cpu) / CYCLE_WIRE_S,
        "target_fraction": 0.10,
        "cycle_wall_us_median": statistics.median(wall) * 1e6,
        # The kernel's share: bare os.write + poll + os.read per motor on the same ptys,
        # no driver code at all. What is left is the driver's Python.
        "io_floor_per_motor_us_median": floor * 1e6,
        "driver_python_per_motor_us_median": (med / n - floor) * 1e6,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--cycles", type=int, default=2000)
    ap.add_argument("--codec-n", type=int, default=50_000)
    args = ap.parse_args()
    out = {"benchmark": "hw_loop", "codec": bench_codec(args.codec_n),
           "cycle": bench_cycle(args.cycles),
           "context": {"python": platform.python_version(), "cpus": os.cpu_count(),
                       "loadavg_1min": os.getloadavg()[0], "machine": platform.machine(),
                       "buses": 3, "motors": 9, "transport": "pty (os.openpty)"}}
    if args.json:
        print(json.dumps(out))
    else:
        for section in ("codec", "cycle", "context"):
            print(section)
            for k, v in out[section].items():
                print(f"  {k:36s} {v:.4g}" if isinstance(v, float) else f"  {k:36s} {v}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
