"""Observation terms of the teacher's extra groups, each named, on (N, ...) arrays (numpy, or
torch tensors on the env's device: the same expressions serve both).

`privileged` is what the teacher's encoder and the student's estimator target read: the base
velocity v_t first (`PRIVILEGED_VEL_DIM` values, the estimator's target), then e_t (friction,
added mass, motor strength, push state) and the design L. `critic` is extra state for the
value function only. A task names the terms of each group in order (`TaskConfig.privileged`,
`TaskConfig.critic`); the group is their concatenation. The policy group o_t is the
deployable layout of wow_orin_policy.observation, one source for the robot and the env."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from wow_orin_policy.arrays import Array, namespace

PRIVILEGED_VEL_DIM = 3  # the first privileged values are v_t; the rest is e_t and L
VELOCITY_SCALE = 2.0  # the privileged and critic observations hold the body velocity x 2


def design_features(designs: Array) -> Array:
    """Design (l_t, l_s) scaled to about [-1, 1] over the design space."""
    return (designs - 0.30) / 0.10


@dataclass
class ObservationInputs:
    """What the privileged and critic terms read, all (N, ...) arrays of one kind but `weight_n`."""

    base_lin_vel_body: Array  # (N, 3) m/s
    base_height: Array  # (N,) m
    target_height: Array  # (N,) m, the base-height reward's target
    friction: Array  # (N,) randomised floor friction
    added_mass: Array  # (N,) kg
    motor_strength: Array  # (N, nu) torque-limit scale
    last_push: Array  # (N, 2) m/s, the last push's velocity kick
    push_active: Array  # (N,) bool, within the push state's window after a push
    designs: Array  # (N, 2) m, (thigh, shin)
    foot_force: Array  # (N, 2) N
    foot_z: Array  # (N, 2) m
    weight_n: float  # the robot's weight, the foot forces' unit


PRIVILEGED_TERMS: dict[str, Callable[[ObservationInputs], Array]] = {
    "base_lin_vel": lambda o: o.base_lin_vel_body * VELOCITY_SCALE,
    "friction": lambda o: (o.friction[:, None] - 0.8) / 0.4,
    "added_mass": lambda o: o.added_mass[:, None],
    "motor_strength": lambda o: (o.motor_strength - 1.0) * 10.0,
    "push_state": lambda o: o.last_push * o.push_active[:, None],
    "design": lambda o: design_features(o.designs),
}
CRITIC_TERMS: dict[str, Callable[[ObservationInputs], Array]] = {
    "height_error": lambda o: (o.base_height[:, None] - o.target_height[:, None]) * 10.0,
    "foot_force": lambda o: o.foot_force / o.weight_n,
    "foot_height": lambda o: o.foot_z * 10.0,
    "base_lin_vel": lambda o: o.base_lin_vel_body * VELOCITY_SCALE,
}
DEFAULT_PRIVILEGED = ("base_lin_vel", "friction", "added_mass", "motor_strength", "push_state", "design")
DEFAULT_CRITIC = ("height_error", "foot_force", "foot_height", "base_lin_vel")


def observation_group(table: dict[str, Callable[[ObservationInputs], Array]], names: tuple[str, ...],
                      inputs: ObservationInputs) -> Array:
    """The group's (N, D) float32 array: the named terms concatenated in order."""
    xp = namespace(inputs.base_height)
    return xp.astype(xp.concatenate([table[k](inputs) for k in names], axis=1), xp.float32)
