"""Faults injected mid-stride, and the bound each detector states (the table: the
package README). Motor faults (`no_reply`, `crc_burst`, `overheat`) go through the A1
emulator's fault control; `imu_silent` silences the emulated VN-100; `policy_killed` sends
policy_node SIGKILL.

The latency is measured at the emulator: from the injection to the first packet of a
healthy motor that carries no stiffness (K_P = 0: damping), counted in bus cycles (that
motor's visits in its bus's packet order: a retry, sent when a loaded machine answers late,
is the same visit) from when a motor fault met its motor (`fault_took_effect`), or in plant
steps (sim time), as the detector counts. hw_node's watchdog
counts from the last command's arrival: its bus cycles are counted from that arrival plus
`watchdog_timeout_s` (the deadline), so the bound states what the watchdog promises (it trips
in the first cycle past the deadline) whatever a loaded machine does to the wall time; the
wall time is reported beside it, and a trip before the deadline is a failure of its own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from wow_orin_hw.a1_protocol import MODE_FOC

KINDS = ("no_reply", "crc_burst", "overheat", "imu_silent", "policy_killed")
MOTOR_KINDS = ("no_reply", "crc_burst", "overheat")  # injected at one motor (the emulator)
EARLY_SLACK_S = 0.02  # a watchdog trip this long before its deadline (arrival stamps apart) is early
DEFAULT_MOTOR = "bus1/0"  # left_knee on the shipped wiring: loaded in every step
REFERENCE_MOTOR = "bus0/0"  # a healthy motor whose packets count the bus cycles
CRC_BURST_CYCLES = 20
WATCHDOG_LOOKBACK = 5  # policy commands searched for the newest that reached the bus


@dataclass(frozen=True)
class FaultSpec:
    kind: str
    motor: str = DEFAULT_MOTOR

    @staticmethod
    def parse(text: str) -> FaultSpec:
        """KIND or KIND:BUS/ID (motor faults), KIND one of KINDS."""
        kind, _, motor = text.partition(":")
        if kind not in KINDS:
            raise ValueError(f"--fault {text[:40]!r}: the kind must be one of {', '.join(KINDS)}")
        if motor and kind not in MOTOR_KINDS:
            raise ValueError(f"--fault {kind} takes no motor")
        return FaultSpec(kind, motor or DEFAULT_MOTOR)

    @property
    def at_motor(self) -> bool:
        """A fault the emulator injects at `motor` (the others have no motor)."""
        return self.kind in MOTOR_KINDS

    @property
    def unit(self) -> str:
        return "sim_s" if self.kind == "imu_silent" else "cycles"

    def bound(self, hw: dict[str, Any], policy_dt: float, sensor_timeout: float, retries: int) -> float:
        """The detector's stated bound, in `unit` (`retries`: the bus's extra attempts per cycle)."""
        period = 1.0 / hw["rate_hz"]
        # Counted in bus cycles from when the fault met the motor: the cycle in progress may have
        # passed the faulted motor already (+1); an A1 reply carries no sequence number, so
        # a reply that a loaded machine delivers late, for one of the attempts sent before
        # the injection (1 + retries of them), is taken as good by a later attempt and resets
        # the count once each (+1 + retries); the damping packet follows the cycle that
        # tripped (+1).
        if self.kind in ("no_reply", "crc_burst"):
            return hw["max_consecutive_failures"] + 3 + retries
        if self.kind == "overheat":  # detected in one cycle, with the same three terms
            return 1 + 3 + retries
        if self.kind == "imu_silent":
            return sensor_timeout + 2 * policy_dt + 2 * period
        # policy_killed, counted from the watchdog's deadline: the cycle in progress (+1), the
        # one that trips (+1), the damping packet in the next (+1), and the few ms between
        # this process's arrival stamp of the last command and hw_node's (+1).
        return 1 + 1 + 1 + 1

    def motor_control(self) -> dict[str, Any]:
        """The A1 emulator's control document that injects a motor fault."""
        field = {"no_reply": {"drop_every": 1}, "crc_burst": {"crc_every": 1},
                 "overheat": {"overheat": True}}[self.kind]
        return {"motors": {self.motor: field}}


def visits(packets: list[tuple[float, int]], motor_id: int, t0: float, t1: float) -> int:
    """The cycles in which the bus polled `motor_id` within (t0, t1]: `packets` are the
    bus's (time, motor id) in time order; back-to-back packets to one motor (its retries)
    are one visit."""
    n, prev = 0, None
    for t, mid in packets:
        if mid == motor_id and prev != motor_id and t0 < t <= t1:
            n += 1
        prev = mid
    return n


def fault_took_effect(history: list[dict[str, Any]], after_n: int, t0: float) -> float:
    """The earliest the injected fault can have met the faulted motor: the later of the
    injection call (`t0`) and its last packet without a fault before the first with one.
    A starved process may take tens of ms to apply a fault, cycles in which the motor
    still answered; counting from here leaves them out and never cuts a faulted cycle."""
    start = t0
    for c in history:
        if c["n"] <= after_n:
            continue
        if c.get("faulted"):
            break
        start = max(start, c["t"])
    return start


def watchdog_start(commands: list[tuple[float, float]], packets: list[tuple[float, float]],
                   tol: float, lookback: int = WATCHDOG_LOOKBACK) -> float:
    """When hw_node's watchdog began to count, read from outside it: this process's arrival
    stamp of the newest command whose target reached the bus. `commands`: (arrival, target)
    in order; `packets`: (time, target) at one motor, in order; steady s, that motor's units.

    A SIGKILL can end a publication after one reader got it: this process then heard a
    command that hw_node never did, and hw_node counts from the one before. hw_node sends the
    newest target it heard in every cycle until it trips, so a command it heard is carried by
    a packet after its stamp; one it missed is not (unless two targets lie within `tol`: then
    the newer counts, the later deadline). The newest `lookback` commands are searched; where
    none reached the bus, the newest one's arrival."""
    recent = commands[-lookback:]
    if not recent:
        return -math.inf
    near = [(t, q) for t, q in packets if t >= recent[0][0]]
    for arrived, target in reversed(recent):
        if any(t >= arrived and abs(q - target) < tol for t, q in near):
            return arrived
    return recent[-1][0]


def first_damping_packet(history: list[dict[str, Any]], after_n: int) -> dict[str, Any] | None:
    """The first packet numbered above `after_n` that carries no stiffness (or is idle)."""
    for c in history:
        if c["n"] > after_n and (c["mode"] != MODE_FOC or c["kp"] == 0.0):
            return c
    return None
