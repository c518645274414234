"""Locomotion for deployment: the locomotion task's rewards and pushes, with a command
stream that covers what a user asks of a robot. A fifth of the draws are exact zero
commands (standing), and each axis of the other draws is zeroed with probability 0.4, so
pure forward, sideways and turn-in-place commands come up in proportion instead of almost
never (a uniform box draw is almost always a diagonal walk while turning). The ranges reach
a little past the evaluated command classes (serl_codesign.command_classes), so none of
them sits at the edge of what was trained.

The tracking kernel is sharper than locomotion's (exp(-|e|²/0.05), not /0.25): under the wide
kernel a robot that stands still when told to sidestep at 0.2 m/s keeps 85 % of the tracking
reward, and a teacher trained so learned to stand for sideways commands (results/README.md,
the deployment teacher's learning curve); under this one it keeps 45 %."""

import dataclasses

from serl_codesign.tasks import locomotion
from serl_codesign.tasks.base import CommandConfig, TaskConfig


def config() -> TaskConfig:
    commands = CommandConfig(vx=(-0.3, 0.8), vy=(-0.3, 0.3), yaw_rate=(-0.6, 0.6), standing_prob=0.15,
                             axis_zero_prob=0.4)
    return dataclasses.replace(locomotion.config(), name="locomotion_deploy", commands=commands,
                               tracking_sigma=0.05)
