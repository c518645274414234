"""Joint-side A1 driver: joint commands in, joint states out, for all buses of a bus map.

Holds the joint -> (bus, motor id) table and the transmission of each joint, turns one
joint-space command into per-bus MotorCommands, runs one parallel poll and converts the
replies back. No policy here: what to command (and when to go limp) is `safety.py`'s.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

from wow_orin_description.robot import RobotSpec

from wow_orin_description import load_robot
from wow_orin_hw.a1_protocol import MODE_FOC, MODE_IDLE, MotorCommand, MotorFeedback
from wow_orin_hw.bus import BusSet, BusWorker, MotorStats
from wow_orin_hw.config import BusConfig, BusMap
from wow_orin_hw.transmission import JointDrive
from wow_orin_hw.transport import Transport, open_transport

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
        self.buses = BusSet(workers, parallel=self.parallel)
        n = len(self.drives)
        self._pos = [NAN] * n
        self._vel = [NAN] * n
        self._eff = [NAN] * n

    def stats(self, joint_index: int) -> MotorStats:
        bi, mid = self.slots[joint_index]
        return self.buses.workers[bi].stats[mid]

    def set_offsets(self, offsets: dict[str, float]) -> None:
        """Apply new zero offsets (motor output rad at joint zero), e.g. after calibration."""
        self.busmap = self.busmap.with_offsets(offsets)
        self.drives = [JointDrive(d.joint, d.gear, d.direction,
                                  float(offsets.get(d.joint.name, d.offset)))
                       for d in self.drives]

    def cycle(self, mode: int, q: Sequence[float], dq: Sequence[float], tau: Sequence[float],
              kp: Sequence[float], kd: Sequence[float]) -> CycleResult:
        """Send one joint-side command to every motor (mode MODE_IDLE ignores the values)
        and return the joint states from the replies."""
        w0 = time.perf_counter()
        c0 = time.thread_time()
        per_bus: list[dict[int, MotorCommand]] = [{} for _ in self.buses.workers]
        for i, (bi, mid) in enumerate(self.slots):
            if mode == MODE_FOC:
                r = self.drives[i].to_rotor(q[i], dq[i], tau[i], kp[i], kd[i])
                per_bus[bi][mid] = MotorCommand(mid, MODE_FOC, r.tau, r.dq, r.q, r.kp, r.kd)
            else:
                per_bus[bi][mid] = MotorCommand(mid, MODE_IDLE)
        c1 = time.thread_time()
        replies = self.buses.cycle(per_bus)
        c2 = time.thread_time()
        feedback: list[MotorFeedback | None] = []
        pos, vel, eff = self._pos, self._vel, self._eff
        for i, (bi, mid) in enumerate(self.slots):
            fb = replies[bi].get(mid)
            feedback.append(fb)
            if fb is not None:
                pos[i], vel[i], eff[i] = self.drives[i].from_rotor(fb.q, fb.dq, fb.tau)
        cpu = (c1 - c0) + (time.thread_time() - c2)
        if self.buses.parallel:
            cpu += sum(w.cpu_s for w in self.buses.workers)
        else:
            cpu += c2 - c1
        return CycleResult(list(pos), list(vel), list(eff), feedback, cpu,
                           time.perf_counter() - w0)

    def joint_state(self, i: int) -> tuple[float, float, float]:
        return self._pos[i], self._vel[i], self._eff[i]

    def close(self) -> None:
        self.buses.close()

