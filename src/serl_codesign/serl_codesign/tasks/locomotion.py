"""Comprehensive locomotion under perturbations: track (vx, vy, yaw rate), pushes every 5 s."""

from serl_codesign.tasks.base import CommandConfig, TaskConfig

STABILITY_WEIGHTS = {
    "lin_vel_z": -2.0,
    "ang_vel_xy": -0.05,
    "orientation": -5.0,
    "base_height": -10.0,
    "torques": -1e-5,
    "dof_vel": -1e-3,
    "action_rate": -0.01,
    "dof_pos_limits": -5.0,
    "hip_pos": -1.0,
    "contact": 0.18,
    "feet_swing_height": -20.0,
    "feet_slip": -0.2,
    "alive": 0.15,
    "termination": -2.0,
}


def config() -> TaskConfig:
    return TaskConfig(
        name="locomotion",
        commands=CommandConfig(),
        push_interval_s=5.0,
        weights={"tracking_lin_vel": 1.0, "tracking_ang_vel": 0.5, **STABILITY_WEIGHTS},
    )
