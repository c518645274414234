"""Motor output <-> rotor (packet) units of the Unitree A1.

The packet speaks rotor side of the internal gear (9.1, read from the joint table's
`spec.a1.gear_ratio`) and in the firmware's own stiffness/damping units. The two factors
are Unitree's documented A1/B1 conversions: K_P = kp / gear² / 26.07 and
K_W = kd / gear² × 100 (26.07 = 16384 / 2π / 100: the firmware works in N·cm and encoder
counts). They are protocol constants, not robot parameters, so they live here.
"""

from __future__ import annotations

from typing import NamedTuple

KP_FACTOR = 26.07
KD_FACTOR = 100.0


class RotorCommand(NamedTuple):
    """Rotor-side values as they go into a MotorCommand."""

    q: float
    dq: float
    tau: float
    kp: float
    kd: float


class OutputState(NamedTuple):
    """Motor output (shaft) side: rad, rad/s, N·m."""

    q: float
    dq: float
    tau: float


def output_to_rotor(q: float, dq: float, tau: float, kp: float, kd: float,
                    gear: float) -> RotorCommand:
    """Output-side command (rad, rad/s, N·m, N·m/rad, N·m·s/rad) -> packet units."""
    g2 = gear * gear
    return RotorCommand(q * gear, dq * gear, tau / gear, kp / g2 / KP_FACTOR, kd / g2 * KD_FACTOR)


def rotor_to_output(q_r: float, dq_r: float, tau_r: float, gear: float) -> OutputState:
    """Feedback in rotor units -> motor output side."""
    return OutputState(q_r / gear, dq_r / gear, tau_r * gear)


def rotor_gains_to_output(kp_protocol: float, kd_protocol: float,
                          gear: float) -> tuple[float, float]:
    """Protocol K_P, K_W -> output-side stiffness and damping (the inverse of the above)."""
    g2 = gear * gear
    return kp_protocol * g2 * KP_FACTOR, kd_protocol * g2 / KD_FACTOR
