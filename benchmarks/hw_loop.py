#!/usr/bin/env python3
"""hw_loop: cost of the A1 driver itself, against the wire time it has to fit in.

1. Codec: MotorCommand.pack and MotorFeedback.unpack per second (single thread).
2. Cycle: the 9-motor driver (3 pty buses, one thread each; then `cycle_single_thread`,
   all three from one thread with one poll(), the bus map's `polling: single_thread`) against the
   a1_emulator in a separate process, with a new command every cycle (every packet freshly
   encoded: the worst case). The driver's own time per cycle is `CycleResult.cpu_s`: the
   calling thread's CPU for the whole cycle (joint <-> rotor, hand-off) plus each bus
   thread's whole CPU since its previous cycle (wake-up, encode, write, poll, read, CRC,
   decode, counters; a blocked wait costs no CPU). It is compared with the cycle's wire
   time at 4.8 Mbaud: 3 motors x (34 + 78) bytes x 10 bits per bus (buses in parallel)
   = 3 x 233 us. A second, instrumented pass splits it: syscalls (write + poll + readv of
   the emulated pty link), codec (encode, CRC check, decode) and the rest (bookkeeping,
   thread hand-off, interpreter), and the fraction is given with and without the pty
   syscalls. By default the bus threads use the C exchange (`_a1_exchange.c`: the
   syscalls and CRC check of a bus's cycle in one call without the GIL);
   `--python-path` measures the pure-Python exchange instead.
3. `--node`: the installed hw_node at 200 Hz against a1_emulator (ptys): its control loop
   period (the main thread paced on a steady deadline) from /diagnostics, then SIGINT:
   how long until the process exits, and the last packets every motor received (must end
   damping..., idle...).
4. Like hw_node (parameter cpu_dma_latency_us, default 0), the benchmark holds a PM QoS
   wake-up latency bound while it measures (wow_orin_hw.realtime): every reply wakes the
   driver from poll(), and a wake from a halted CPU is most of its kernel time.
   `--cpu-dma-latency-us -1` measures without it.

Usage: python benchmarks/hw_loop.py [--json] [--cycles N] [--cpu-dma-latency-us US] [--node [--node-s S]]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import resource
import select
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from wow_orin_hw import a1_protocol, bus, transport
from wow_orin_hw.a1_protocol import (
    COMMAND_SIZE,
    FEEDBACK_SIZE,
    MODE_FOC,
    CommandEncoder,
    FeedbackChecker,
    MotorCommand,
    MotorFeedback,
    feedback_from_checked,
)
from wow_orin_hw.config import load_bus_map
from wow_orin_hw.driver import A1Driver
from wow_orin_hw.realtime import CpuLatencyHold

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
    enc, chk = CommandEncoder(), FeedbackChecker()
    buf = bytearray(reply)
    best_enc = best_dec = float("inf")
    for _ in range(3):  # the bus's hot path: encode into a buffer, check in place, build
        t0 = time.perf_counter()
        for _ in range(n):
            enc.encode(1, MODE_FOC, 1.5, -3.25, 2.0, 0.1, 3.0)
        t1 = time.perf_counter()
        for _ in range(n):
            if chk.crc_ok(buf):
                feedback_from_checked(buf)
        t2 = time.perf_counter()
        best_enc, best_dec = min(best_enc, t1 - t0), min(best_dec, t2 - t1)
    return {"pack_per_s": n / best_pack, "unpack_per_s": n / best_unpack,
            "packets_per_s": 2 * n / (best_pack + best_unpack),
            "pack_us": best_pack / n * 1e6, "unpack_us": best_unpack / n * 1e6,
            "hot_encode_us": best_enc / n * 1e6, "hot_decode_us": best_dec / n * 1e6,
            "hot_packets_per_s": 2 * n / (best_enc + best_dec)}


class _Split:
    """Instrumented pass: thread CPU of the transport syscalls and of the codec calls."""

    def __init__(self) -> None:
        self.sys_s = 0.0
        self.codec_s = 0.0
        self.calls = 0
        self._saved: list[tuple[object, str, object]] = []

    def install(self) -> None:
        clock = time.thread_time
        split = self

        def patch(owner: object, name: str, attr: str) -> None:
            orig = getattr(owner, name)
            self._saved.append((owner, name, orig))

            def timed(*a: object, **k: object) -> object:
                t0 = clock()
                try:
                    return orig(*a, **k)
                finally:
                    setattr(split, attr, getattr(split, attr) + clock() - t0)
            setattr(owner, name, timed)

        orig_x = transport.FdTransport.exchange_into

        def exchange_into(tr, packet, reply, timeout):  # noqa: ANN001, ANN202
            # The syscalls only (the Python around them counts as the rest).
            t0 = clock()
            n = orig_x(tr, packet, reply, timeout)
            split.sys_s += clock() - t0
            split.calls += 1
            return n
        self._saved.append((transport.FdTransport, "exchange_into", orig_x))
        transport.FdTransport.exchange_into = exchange_into
        orig_c = transport._c_exchange_buses
        if orig_c is not None:  # the C exchange: its syscalls plus a few ns of CRC
            def c_call(*a):  # noqa: ANN002, ANN202
                t0 = clock()
                r = orig_c(*a)
                split.sys_s += clock() - t0
                split.calls += 1
                return r
            self._saved.append((transport, "_c_exchange_buses", orig_c))
            transport._c_exchange_buses = c_call
        if bus._c_encode is not None:
            patch(bus, "_c_encode", "codec_s")
        patch(a1_protocol.CommandEncoder, "encode", "codec_s")
        patch(a1_protocol.FeedbackChecker, "crc_ok", "codec_s")
        patch(bus, "feedback_from_checked", "codec_s")

    def remove(self) -> None:
        for owner, name, orig in reversed(self._saved):
            setattr(owner, name, orig)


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


def bench_cycle(cycles: int, polling: str) -> dict[str, float]:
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
        raw = dataclasses.replace(load_bus_map(host_map), polling=polling)
        driver = A1Driver(raw)
        if driver.buses.single_thread != (polling == "single_thread"):
            raise RuntimeError(f"polling {polling!r} is not available (C exchange not built?)")
        n = driver.spec.num_joints
        q, dq, tau = [0.1] * n, [0.2] * n, [0.5] * n
        kp = [j.kp for j in driver.spec.joints]
        kd = [j.kd for j in driver.spec.joints]
        for _ in range(200):  # warm-up
            driver.cycle(MODE_FOC, q, dq, tau, kp, kd)

        def run(k: int) -> tuple[list[float], list[float], int, float, float]:
            cpu, wall, failed = [], [], 0
            ru0 = resource.getrusage(resource.RUSAGE_SELF)
            for c in range(k):
                x = 0.1 + 1e-3 * (c % 97)  # a new command every cycle: nothing reused
                r = driver.cycle(MODE_FOC, [x] * n, dq, tau, kp, kd)
                cpu.append(r.cpu_s)
                wall.append(r.wall_s)
                failed += sum(fb is None for fb in r.feedback)
            ru1 = resource.getrusage(resource.RUSAGE_SELF)
            return (cpu, wall, failed, (ru1.ru_utime - ru0.ru_utime) / k,
                    (ru1.ru_stime - ru0.ru_stime) / k)

        cpu, wall, failed, user_s, sys_s = run(cycles)
        split = _Split()
        split.install()
        try:
            cpu_i, _, _, _, _ = run(cycles)
        finally:
            split.remove()
        floor = io_floor(driver, cycles)
        driver.close()
    finally:
        emu.terminate()
        emu.wait(timeout=10)
    cpu.sort()
    med = statistics.median(cpu)
    per_cycle = cycles / 1.0
    sys_c = split.sys_s / per_cycle
    codec_c = split.codec_s / per_cycle
    total_i = statistics.fmean(cpu_i)
    mean = statistics.fmean(cpu)
    return {
        "polling": polling,
        "cycles": cycles,
        "commands": "new every cycle (every packet encoded)",
        "failed_exchanges": failed,
        "driver_cpu_per_cycle_us_median": med * 1e6,
        "driver_cpu_per_cycle_us_mean": mean * 1e6,
        "driver_cpu_per_cycle_us_p90": cpu[int(0.9 * len(cpu))] * 1e6,
        "driver_cpu_per_motor_us_median": med / n * 1e6,
        "process_cpu_per_cycle_us_user": user_s * 1e6,
        "process_cpu_per_cycle_us_sys": sys_s * 1e6,
        "cycle_wire_time_us": CYCLE_WIRE_S * 1e6,
        "fraction_of_wire_time_median": med / CYCLE_WIRE_S,
        "fraction_of_wire_time_mean": mean / CYCLE_WIRE_S,
        "target_fraction": 0.10,
        "cycle_wall_us_median": statistics.median(wall) * 1e6,
        # Instrumented pass (means per cycle; the timers add a little to every part).
        "split_total_us_mean": total_i * 1e6,
        "split_pty_syscalls_us_mean": sys_c * 1e6,
        "split_codec_us_mean": codec_c * 1e6,
        "split_rest_us_mean": (total_i - sys_c - codec_c) * 1e6,
        "fraction_including_pty_syscalls_mean": total_i / CYCLE_WIRE_S,
        "fraction_excluding_pty_syscalls_mean": (total_i - sys_c) / CYCLE_WIRE_S,
        # Bare os.write + poll + os.read per motor on the same ptys, one thread, no driver.
        "io_floor_per_motor_us_median": floor * 1e6,
        # The same for the cycle's 9 exchanges: what any driver that blocks for each reply
        # pays in syscalls alone, as a fraction of the wire time.
        "io_floor_fraction_of_wire_time": n * floor / CYCLE_WIRE_S,
    }


def bench_node(seconds: float, active: bool = True) -> dict[str, object]:
    """hw_node's loop period over `seconds` (idle, or active on held commands), then the
    SIGINT -> exit time and each motor's last packets."""
    import re
    import signal

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger

    from wow_orin_description import load_robot

    root = Path(__file__).resolve().parents[1]
    exe = root / "install" / "wow_orin_hw" / "lib" / "wow_orin_hw"
    tmp = Path(tempfile.mkdtemp(prefix="hw_node_bench_"))
    host, state = tmp / "host.yaml", tmp / "state.json"
    env = {**os.environ, "ROS_DOMAIN_ID": os.environ.get("ROS_DOMAIN_ID", "77"),
           "ROS_AUTOMATIC_DISCOVERY_RANGE": os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")}
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    emu = subprocess.Popen([str(exe / "a1_emulator"), "--frozen", "--write-bus-config", str(host),
                            "--state-file", str(state)], env=env,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    node = None
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    client = rclpy.create_node("hw_loop_bench", context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(client)
    try:
        end = time.monotonic() + 60
        while not host.exists():
            if time.monotonic() > end or emu.poll() is not None:
                raise RuntimeError("a1_emulator did not start")
            time.sleep(0.05)
        node = subprocess.Popen([str(exe / "hw_node"), "--ros-args", "-p", f"bus_config:={host}",
                                 "-p", "rate_hz:=200.0", "-p", "watchdog_timeout_s:=0.5"], env=env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        diag: dict[str, str] = {}
        client.create_subscription(DiagnosticArray, "/diagnostics", lambda m: diag.update(
            {kv.key: kv.value for s in m.status if s.name == "wow_orin_hw: controller" for kv in s.values}), 10)
        pub = client.create_publisher(JointState, "/joint_commands",
                                      QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        robot = load_robot()
        cmd = JointState(name=robot.joint_names, position=robot.default_pose())

        def spin(t: float, publish: bool) -> None:
            stop = time.monotonic() + t
            while time.monotonic() < stop:
                executor.spin_once(timeout_sec=0.02)
                if publish:
                    pub.publish(cmd)

        end = time.monotonic() + 60
        while "loop_period_mean_ms" not in diag and time.monotonic() < end:
            spin(0.1, False)
        if active:
            for name in ("damping", "activate"):
                cli = client.create_client(Trigger, f"/hw_node/{name}")
                cli.wait_for_service(timeout_sec=30)
                while True:
                    spin(0.1, True)
                    fut = cli.call_async(Trigger.Request())
                    while not fut.done():
                        spin(0.02, True)
                    if fut.result().success:
                        break
        spin(seconds, active)
        sample = dict(diag)
        t0 = time.monotonic()
        node.send_signal(signal.SIGINT)
        _, err = node.communicate(timeout=30)
        exit_s = time.monotonic() - t0
        time.sleep(0.2)
        motors = json.loads(state.read_text())["motors"]
        letters = {k: "".join("I" if c["mode"] == 0 else "A" if c["kp"] > 0 else "D" if c["kd"] > 0 else "Z"
                              for c in m["history"]) for k, m in motors.items()}
        return {"rate_hz": 200.0, "mode": sample.get("mode"), "reason": sample.get("reason"), "seconds": seconds,
                "loop_period_mean_ms": float(sample["loop_period_mean_ms"]),
                "loop_period_max_ms": float(sample["loop_period_max_ms"]),
                "cycle_wall_mean_ms": float(sample["cycle_wall_mean_ms"]),
                "cycle_wall_max_ms": float(sample["cycle_wall_max_ms"]),
                "sigint_to_exit_s": exit_s, "exit_code": node.returncode,
                "traceback": "Traceback" in err,
                "last_packets_damping_then_idle": all(re.search(r"D+I+$", v) for v in letters.values()),
                "last_packets_bus0_0": letters.get("bus0/0", "")}
    finally:
        if node is not None and node.poll() is None:
            node.kill()
        emu.terminate()
        emu.wait(timeout=10)
        executor.shutdown()
        client.destroy_node()
        rclpy.shutdown(context=ctx)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--cycles", type=int, default=2000)
    ap.add_argument("--codec-n", type=int, default=50_000)
    ap.add_argument("--python-path", action="store_true",
                    help="measure the pure-Python exchange instead of the C one")
    ap.add_argument("--cpu-dma-latency-us", type=int, default=0,
                    help="PM QoS bound held while measuring, as hw_node does (-1: none)")
    ap.add_argument("--node", action="store_true",
                    help="only the installed hw_node: loop period, SIGINT -> exit, last packets")
    ap.add_argument("--node-s", type=float, default=5.0, help="seconds of hw_node loop to sample")
    args = ap.parse_args()
    if args.node:
        out = {"benchmark": "hw_loop", "node": bench_node(args.node_s),
               "context": {"cpus": os.cpu_count(), "loadavg_1min": os.getloadavg()[0]}}
        print(json.dumps(out) if args.json else json.dumps(out, indent=1))
        return 0
    hold = CpuLatencyHold(args.cpu_dma_latency_us)
    if args.python_path:
        transport._c_exchange_buses = bus._c_encode = None
    load0 = os.getloadavg()
    out = {"benchmark": "hw_loop", "codec": bench_codec(args.codec_n),
           "cycle": bench_cycle(args.cycles, "threads"),
           "cycle_single_thread": (None if args.python_path
                                   else bench_cycle(args.cycles, "single_thread")),
           "context": {"python": platform.python_version(), "cpus": os.cpu_count(),
                       "loadavg_1min_start": load0[0], "loadavg_1min": os.getloadavg()[0],
                       "machine": platform.machine(),
                       "buses": 3, "motors": 9, "transport": "pty (os.openpty)",
                       "exchange": "c" if transport._c_exchange_buses is not None else "python",
                       "cpu_dma_latency": hold.status}}
    hold.release()
    if args.json:
        print(json.dumps(out))
    else:
        for section in ("codec", "cycle", "cycle_single_thread", "context"):
            if out[section] is None:
                continue
            print(section)
            for k, v in out[section].items():
                print(f"  {k:36s} {v:.4g}" if isinstance(v, float) else f"  {k:36s} {v}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
