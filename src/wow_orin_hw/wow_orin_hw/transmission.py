"""Joint <-> motor output <-> rotor for one Wow Orin joint.

Joint side is what ROS sees (rad, rad/s, N·m, N·m/rad). Between the joint and the A1
output sits the joint's transmission (ratio from the joint table: direct 1, knee belt 1.5,
ankle Bowden 2.0): joint torque = ratio × output torque, joint angle = output angle /
ratio. Hence output stiffness = joint stiffness / ratio² (same for damping). Then a per
joint direction sign (±1, how the motor is mounted) and a zero offset: the motor output
angle (rad) read when the joint is at zero (what calibration measures; the A1 encoder's
zero changes at every power-up).

    q_out   = direction · ratio · q_joint + offset
    dq_out  = direction · ratio · dq_joint
    tau_out = direction · tau_joint / ratio
    kp_out  = kp_joint / ratio²,  kd_out = kd_joint / ratio²

The shared hip-roll motor drives left_hip_roll (the actuated coordinate) one to one;
right_hip_roll is its passive twin (`spec.coupled_joint`) and is not driven separately.
"""

from __future__ import annotations

from dataclasses import dataclass

from wow_orin_description.robot import JointSpec
from wow_orin_hw.units import OutputState, RotorCommand, output_to_rotor, rotor_to_output


@dataclass(frozen=True, slots=True)
class JointDrive:
    """The full chain of one joint: transmission, mounting and the A1 gear."""

    joint: JointSpec
    gear: float
    direction: int = 1
    offset: float = 0.0

    @property
    def ratio(self) -> float:
        return self.joint.transmission_ratio

    def joint_to_output(self, q: float, dq: float, tau: float, kp: float,
                        kd: float) -> tuple[float, float, float, float, float]:
        r, s = self.ratio, self.direction
        return (s * r * q + self.offset, s * r * dq, s * tau / r, kp / (r * r), kd / (r * r))

    def to_rotor(self, q: float, dq: float, tau: float, kp: float, kd: float) -> RotorCommand:
        """Joint-side command -> the packet's rotor-side values."""
        return output_to_rotor(*self.joint_to_output(q, dq, tau, kp, kd), self.gear)

    def output_to_joint(self, q_out: float, dq_out: float, tau_out: float) -> OutputState:
        r, s = self.ratio, self.direction
        return OutputState(s * (q_out - self.offset) / r, s * dq_out / r, s * tau_out * r)

    def from_rotor(self, q_r: float, dq_r: float, tau_r: float) -> OutputState:
        """Feedback rotor values -> joint position, velocity, effort."""
        return self.output_to_joint(*rotor_to_output(q_r, dq_r, tau_r, self.gear))
