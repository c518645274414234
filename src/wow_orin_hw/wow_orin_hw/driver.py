"""Joint-side A1 driver: joint commands in, joint states out, for all buses of a bus map.

Holds the joint -> (bus, motor id) table and the transmission of each joint, turns one
joint-space command into per-bus MotorCommands, runs one parallel poll and converts the
replies back. No policy here: what to command (and when to go limp) is `safety.py`'s.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

from wow_orin_description import load_robot
from wow_orin_description.robot import RobotSpec
from wow_orin_hw.a1_protocol import (
    DQ_SCALE,
    MODE_FOC,
    MODE_IDLE,
    POS_SCALE,
    TAU_SCALE,
    MotorFeedback,
)
from wow_orin_hw.bus import BusSet, BusWorker, MotorStats
from wow_orin_hw.config import BusConfig, BusMap
from wow_orin_hw.transmission import JointDrive
from wow_orin_hw.transport import Transport, open_transport
from wow_orin_hw.units import KD_FACTOR, KP_FACTOR

NAN = float("nan")


@dataclass
class CycleResult:
    """One control cycle's outcome, joint side, in joint-table order."""

    position: list[float]
    velocity: list[float]
    effort: list[float]
    feedback: list[MotorFeedback | None]  # None: this motor failed this cycle
    cpu_s: float  # driver's own CPU time this cycle (all bus threads + bookkeeping)
    wall_s: float


@dataclass
class A1Driver:
    busmap: BusMap
    spec: RobotSpec = field(default_factory=load_robot)
    transports: list[Transport] | None = None  # default: open what the bus map says
    parallel: bool = True

    def __post_init__(self) -> None:
        spec = self.spec
        assert spec.a1 is not None, "a robot driven by A1 motors"
        self.joint_names = spec.joint_names
        where: dict[str, tuple[int, BusConfig, int, int, float]] = {}
        for bi, bus in enumerate(self.busmap.buses):
            for m in bus.motors:
                where[m.joint] = (bi, bus, m.id, m.direction, m.offset)
        self.slots: list[tuple[int, int]] = []
        self.drives: list[JointDrive] = []
        for j in spec.joints:
            bi, bus, mid, direction, offset = where[j.name]
            self.slots.append((bi, mid))
            self.drives.append(JointDrive(j, spec.a1.gear_ratio, direction, offset))
        if self.transports is None:
            opened: list[Transport] = []
            try:
                for bus in self.busmap.buses:
                    opened.append(open_transport(bus))
            except Exception:
                for t in opened:
                    t.close()
                raise
            self.transports = opened
        workers = [BusWorker(b, t) for b, t in zip(self.busmap.buses, self.transports,
                                                   strict=True)]
        self.buses = BusSet(workers, parallel=self.parallel, polling=self.busmap.polling)
        n = len(self.drives)
        self._pos = [NAN] * n
        self._vel = [NAN] * n
        self._eff = [NAN] * n
        self._build_fast()

    def _build_fast(self) -> None:
        """Per-bus motor id lists, each joint's (bus, position) and its conversion
        coefficients, so a cycle builds no MotorCommand / RotorCommand / OutputState.
        The arithmetic is `JointDrive.to_rotor` / `from_rotor` operation for operation, so
        the values are bit-identical."""
        self._bus_ids: list[list[int]] = [[] for _ in self.busmap.buses]
        self._where: list[tuple[int, int]] = []
        for bi, mid in self.slots:
            self._where.append((bi, len(self._bus_ids[bi])))
            self._bus_ids[bi].append(mid)
        self._coef = []
        for d in self.drives:
            r, s, g = d.ratio, d.direction, d.gear
            self._coef.append((s * r, d.offset, g, s, r, r * r, g * g))
        self._idle = [[(MODE_IDLE, 0.0, 0.0, 0.0, 0.0, 0.0)] * len(ids)
                      for ids in self._bus_ids]

    def stats(self, joint_index: int) -> MotorStats:
        bi, mid = self.slots[joint_index]
        return self.buses.workers[bi].stats[mid]

    def failed_cycles(self, joint_index: int) -> int:
        """Cycles in a row the joint's motor was not heard, a bus that missed its cycle
        budget included (what the safety layer counts)."""
        return self.buses.failed_cycles(*self.slots[joint_index])

    def set_offsets(self, offsets: dict[str, float]) -> None:
        """Apply new zero offsets (motor output rad at joint zero), e.g. after calibration."""
        self.busmap = self.busmap.with_offsets(offsets)
        self.drives = [JointDrive(d.joint, d.gear, d.direction,
                                  float(offsets.get(d.joint.name, d.offset)))
                       for d in self.drives]
        self._build_fast()

    def cycle(self, mode: int, q: Sequence[float], dq: Sequence[float], tau: Sequence[float],
              kp: Sequence[float], kd: Sequence[float]) -> CycleResult:
        """Send one joint-side command to every motor (mode MODE_IDLE ignores the values)
        and return the joint states from the replies.

        `cpu_s` is all the CPU this cycle cost the driver: this thread from entry to return
        (conversions, hand-off to the bus threads) plus each bus thread's whole CPU since
        its previous cycle (wake-up, encode, syscalls, decode, counters, hand-back)."""
        w0 = time.perf_counter()
        c0 = time.thread_time()
        if mode == MODE_FOC:
            per_bus: list[list[tuple[int, float, float, float, float, float]]] = [
                [None] * len(ids) for ids in self._bus_ids]  # type: ignore[list-item]
            kpf, kdf = KP_FACTOR, KD_FACTOR
            for i, (sr, o, g, s, r, rr, g2) in enumerate(self._coef):
                bi, k = self._where[i]
                # = output_to_rotor(*JointDrive.joint_to_output(...), gear)
                per_bus[bi][k] = (MODE_FOC, s * tau[i] / r / g, sr * dq[i] * g,
                                  (sr * q[i] + o) * g, kp[i] / rr / g2 / kpf,
                                  kd[i] / rr / g2 * kdf)
        else:
            per_bus = self._idle
        replies = self.buses.cycle_values(self._bus_ids, per_bus)
        feedback: list[MotorFeedback | None] = []
        pos, vel, eff = self._pos, self._vel, self._eff
        for i, (_sr, o, g, s, r, _rr, _g2) in enumerate(self._coef):
            bi, k = self._where[i]
            fb = replies[bi][k]
            feedback.append(fb)
            if fb is not None:  # = JointDrive.from_rotor(fb.q, fb.dq, fb.tau)
                pos[i] = s * (fb.pos_raw / POS_SCALE / g - o) / r
                vel[i] = s * (fb.w_raw / DQ_SCALE / g) / r
                eff[i] = s * (fb.t_raw / TAU_SCALE * g) * r
        cpu = time.thread_time() - c0
        if self.buses.parallel:
            cpu += sum(w.thread_cpu_s for w in self.buses.workers)
        return CycleResult(list(pos), list(vel), list(eff), feedback, cpu,
                           time.perf_counter() - w0)

    def damp_then_idle(self, damping_kd: Sequence[float], rate_hz: float, damping_s: float,
                       idle_packets: int) -> None:
        """Shutdown: every reachable motor damped for `damping_s`, then `idle_packets` idle
        cycles, at `rate_hz`. Never raises (the buses must close after it whatever happens):
        a failure ends it with one line on stderr."""
        zero = [0.0] * len(self.drives)
        period = 1.0 / rate_hz
        steps = max(1, round(damping_s * rate_hz))
        for mode, gains, count in ((MODE_FOC, damping_kd, steps), (MODE_IDLE, zero, idle_packets)):
            for _ in range(count):
                t0 = time.monotonic()
                try:
                    self.cycle(mode, zero, zero, zero, zero, gains)
                except Exception as e:  # noqa: BLE001
                    why = " ".join(f"{type(e).__name__}: {e}".split())[:160]
                    print(f"hw_node: stopping the motors: {why}", file=sys.stderr, flush=True)
                    return
                left = period - (time.monotonic() - t0)
                if left > 0.0:
                    time.sleep(left)

    def joint_state(self, i: int) -> tuple[float, float, float]:
        return self._pos[i], self._vel[i], self._eff[i]

    def close(self) -> None:
        self.buses.close()

