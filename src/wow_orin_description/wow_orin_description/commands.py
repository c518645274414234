"""The /joint_commands contract, written once for every node that sends or follows it.

A command is a sensor_msgs/JointState read as plain fields (so this module needs no ROS):

- `name` is required and names joints of the robot's table, each at most once. A command may
  name a subset: the joints it does not name keep their previous targets.
- `position` has one value per name (rad). `velocity` (rad/s, a velocity target) and `effort`
  (N m, feed-forward) are empty (read as zeros) or have one value per name.
- Every value is finite.
- The **damping request** (the safe state: no stiffness, damping only) is the one exception:
  known names, an EMPTY position, an all-zero velocity per name, and an empty or all-zero
  effort. It damps the whole robot, whichever joints it names.
  `damping_request(names)` builds its fields.

`parse_joint_command` turns the fields into `JointTargets` in table order, `DAMPING`, or raises
`CommandError` naming what was wrong; a node then keeps its last good command.

The node that follows the commands says on `HARDWARE_MODE_TOPIC` (std_msgs/String, reliable,
transient local) whether they are in force: one of `HARDWARE_MODES`. Only `active` means the
targets are applied at full gain; a commander holds the measured pose until then.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Final

import numpy as np

MAX_REASON_NAMES = 3  # an error names at most this many offending joints (untrusted input)

HARDWARE_MODE_TOPIC: Final = "hardware_mode"
IDLE, DAMPING_MODE, RAMPING, ACTIVE, FAULT = "idle", "damping", "ramping", "active", "fault"
HARDWARE_MODES: Final = (IDLE, DAMPING_MODE, RAMPING, ACTIVE, FAULT)


class CommandError(ValueError):
    """A /joint_commands message that breaks the contract; the message says how."""


class _Damping(Enum):
    """A one-member enum, so that `cmd is DAMPING` narrows the parse result to JointTargets."""

    DAMPING = "damping"

    def __repr__(self) -> str:
        return "DAMPING"


DAMPING: Final = _Damping.DAMPING
"""The parse result of a damping request."""


@dataclass(frozen=True)
class JointTargets:
    """One command in table order. `mask[i]` is True for the joints the command names;
    elsewhere position/velocity/effort are 0 and the joint keeps its previous target."""

    mask: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray

    def merged_into(self, previous_position: np.ndarray) -> np.ndarray:
        """Position targets for every joint: this command's where named, `previous_position` elsewhere."""
        return np.where(self.mask, self.position, previous_position)


def damping_request(names: Sequence[str]) -> dict[str, list]:
    """The fields of a damping request for these joints: names, no position, zero velocity."""
    return {"name": list(names), "position": [], "velocity": [0.0] * len(names), "effort": []}


def _short(names: Sequence[str]) -> str:
    shown = [str(n)[:40] for n in list(names)[:MAX_REASON_NAMES]]
    more = len(names) - len(shown)
    return ", ".join(repr(n) for n in shown) + (f" and {more} more" if more > 0 else "")


def parse_joint_command(table: Sequence[str], name: Sequence[str], position: Sequence[float],
                        velocity: Sequence[float] = (), effort: Sequence[float] = ()) -> JointTargets | _Damping:
    """Read one /joint_commands message against the joint table `table` (see the module doc)."""
    names, n = list(name), len(name)
    if n == 0:
        raise CommandError("no joint names (a command must name its joints)")
    index = {j: i for i, j in enumerate(table)}
    unknown = [x for x in names if x not in index]
    if unknown:
        raise CommandError(f"unknown joint names: {_short(unknown)}")
    if len(set(names)) != n:
        raise CommandError("a joint is named twice")
    if len(position) == 0 and len(velocity) == n and not any(velocity) and not any(effort) \
            and len(effort) in (0, n):
        return DAMPING
    if len(position) != n:
        raise CommandError(f"{n} names but {len(position)} positions")
    for label, values in (("velocity", velocity), ("effort", effort)):
        if len(values) not in (0, n):
            raise CommandError(f"{n} names but {len(values)} {label} values")
    fields = []
    for values in (position, velocity, effort):
        v = [float(x) for x in values] if len(values) else [0.0] * n
        if not all(math.isfinite(x) for x in v):
            raise CommandError("NaN or inf in the command")
        fields.append(v)
    idx = np.array([index[x] for x in names])
    out = [np.zeros(len(table)) for _ in range(3)]
    for arr, v in zip(out, fields, strict=True):
        arr[idx] = v
    mask = np.zeros(len(table), dtype=bool)
    mask[idx] = True
    return JointTargets(mask, *out)
