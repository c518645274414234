"""Fault detectors that need history, as plain logic (no ROS, no I/O).

The A1 encoder is absolute over one rotor turn only, so a miscount (a reset motor, a
turn lost at power-up) moves a joint by a whole rotor turn at once while staying inside
the limits: 0.46 rad at the knee. Two detectors catch what the limit check cannot:

- `StepDetector`: a measured position that moved between two replies by more than the
  motor can physically turn in the longest time the two readings can be apart (its speed
  limit × `STEP_SLACK`, plus a floor for the encoder's quantum);
- `TrackingDetector`: a target the joint has not followed, by more than a bound, for
  longer than a hold time (a joint that cannot move: blocked, wrongly wired, or reading a
  position that is not where it is).

Each returns one line per offending joint, naming it; the node turns them into a trip
to damping.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from wow_orin_description.robot import JointSpec

STEP_SLACK = 1.2  # a back-driven A1 can exceed its rated speed a little; a turn jump is far beyond
STEP_FLOOR_RAD = 0.01  # encoder quantum and stamp jitter at the joint, rad


class StepDetector:
    """Position steps per cycle beyond what the motor can do."""

    def __init__(self, joints: Sequence[JointSpec]) -> None:
        self.joints = list(joints)
        self.reset()

    def reset(self) -> None:
        """Forget the previous readings (new offsets move every reading on purpose)."""
        n = len(self.joints)
        self.last_q = [math.nan] * n
        self.last_t = [math.nan] * n  # the start of the exchange that read it

    def bound(self, i: int, dt: float) -> float:
        return self.joints[i].velocity_limit * STEP_SLACK * dt + STEP_FLOOR_RAD

    def update(self, now: float, position: Sequence[float], replied: Sequence[bool],
               started: float | None = None) -> list[str]:
        """Compare each fresh reading with the previous one of the same joint. A motor
        samples its encoder somewhere between the exchange's start (`started`, default
        `now`) and its end (`now`), so two readings can be up to this exchange's end minus
        the last one's start apart: a bus cycle that ran late, read against a prompt one,
        is not a jump (a 3 ms cycle stamped 1.1 ms after the last tripped a knee at speed)."""
        started = now if started is None else started
        faults = []
        for i, (q, ok) in enumerate(zip(position, replied, strict=True)):
            if not (ok and math.isfinite(q)):
                continue
            q0, t0 = self.last_q[i], self.last_t[i]
            self.last_q[i], self.last_t[i] = q, started
            if math.isnan(q0):
                continue
            step, limit = abs(q - q0), self.bound(i, now - t0)
            if step > limit:
                faults.append(f"{self.joints[i].name}: position step {step:.3f} rad in up to "
                              f"{1e3 * (now - t0):.1f} ms, beyond the motor's {limit:.3f} rad")
        return faults


class TrackingDetector:
    """|target − measured| > bound_rad, held for longer than hold_s."""

    def __init__(self, joints: Sequence[JointSpec], bound_rad: float, hold_s: float) -> None:
        self.names = [j.name for j in joints]
        self.bound_rad = bound_rad
        self.hold_s = hold_s
        self.reset()

    def reset(self) -> None:
        self.since = [math.inf] * len(self.names)

    def update(self, now: float, targets: Sequence[float], position: Sequence[float]) -> list[str]:
        """Call on every cycle in which the targets are in force (active, ramp done);
        `reset` whenever they are not."""
        faults = []
        for i, (qt, q) in enumerate(zip(targets, position, strict=True)):
            err = abs(qt - q) if math.isfinite(q) else math.inf
            if err <= self.bound_rad:
                self.since[i] = math.inf
                continue
            self.since[i] = min(self.since[i], now)
            held = now - self.since[i]
            if held > self.hold_s:
                faults.append(f"{self.names[i]}: tracking error {err:.3f} rad > "
                              f"{self.bound_rad:g} rad for {held:.2f} s")
        return faults
