"""Event terms: the random draws and perturbations of an episode, each named with when it runs.

- `reset`: at every episode's reset, for the envs that reset (domain randomisation: friction,
  added mass, COM offset, motor strength, gains, damping; one draw per replica index under the
  fair rule, `RandomizationConfig.streams`);
- `step`: every control step (the pushes: the engine kicks the base every
  `TaskConfig.push_interval_s`, fairly shared between individuals per `EnvConfig.pushes`;
  this term keeps the push state the privileged observation carries for `PUSH_STATE_S`);
- `interval`: every `TaskConfig.commands.resample_s` and at a full reset (the velocity
  commands, one draw per replica index or per robot, `EnvConfig.commands`).

The draws stay on the host (numpy streams: the same numbers on every backend); what they
change reaches the env's arrays (numpy, or torch tensors on its device) through the env.
A task names the events it uses (`TaskConfig.events`); one it leaves out does not happen (no
randomisation, no pushes, or the commands of the first draw held)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np

from wow_orin_policy.arrays import Array, namespace

PUSH_STATE_S = 0.5  # how long after a push the privileged push state shows it


class EventTarget(Protocol):
    """What the event terms act on (SerlEnv)."""

    dt: float
    push_timer: Array  # (N,) numpy or a tensor on the env's device

    @property
    def engine(self): ...

    def resample_commands(self) -> None: ...


EventMode = Literal["reset", "step", "interval"]


@dataclass(frozen=True)
class EventTerm:
    mode: EventMode
    apply: Callable[[EventTarget, np.ndarray], None]  # (env, the env ids it acts on)


def _randomize_physics(env: EventTarget, ids: np.ndarray) -> None:
    env.engine.randomize(ids)


def _push_state(env: EventTarget, ids: np.ndarray) -> None:
    timer = env.push_timer
    xp = namespace(timer)
    timer -= env.dt
    xp.maximum_(timer, 0.0)
    pushed = env.engine.push_active  # host bools: the engine schedules the pushes
    if pushed.any():  # (an upload only on a push's step)
        timer[xp.asarray(pushed)] = PUSH_STATE_S


def _resample_commands(env: EventTarget, ids: np.ndarray) -> None:
    env.resample_commands()


EVENT_TERMS: dict[str, EventTerm] = {
    "randomize_physics": EventTerm("reset", _randomize_physics),
    "push_robots": EventTerm("step", _push_state),
    "resample_commands": EventTerm("interval", _resample_commands),
}
DEFAULT_EVENTS = ("randomize_physics", "push_robots", "resample_commands")


def run_events(names: tuple[str, ...], mode: EventMode, env: EventTarget, ids: np.ndarray) -> None:
    """The task's events of `mode`, in the task's order."""
    for k in names:
        term = EVENT_TERMS[k]
        if term.mode == mode:
            term.apply(env, ids)
