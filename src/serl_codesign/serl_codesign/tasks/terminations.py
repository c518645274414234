"""Termination terms: each a named rule that ends an episode as a fall, on (N, ...) arrays
(numpy, or torch tensors on the env's device: the same expressions serve both).

A task names the terms it uses (`TaskConfig.terminations`); an episode is terminated when any
of them fires, and `SerlEnv.step` logs each term's rate over the episodes that ended
(`extras["episode"]["term_<name>"]`) beside the overall `fall_rate`. Time-outs are not a
fall: the env reports them apart (`extras["time_outs"]`), as rsl_rl expects."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from wow_orin_policy.arrays import Array, namespace


@dataclass
class TerminationInputs:
    """What the termination terms read, all (N, ...) arrays of one kind but the two thresholds."""

    finite: Array  # (N,) bool, the engine state holds no NaN/inf
    base_height: Array  # (N,) m
    standing_height: Array  # (N,) m, the design's standing base height
    gravity: Array  # (N, 3) projected gravity in the body frame
    height_ratio: float  # fallen below this fraction of the standing height
    gravity_z: float  # fallen when the projected gravity's z is above this (tilted over)


def _non_finite(t: TerminationInputs) -> Array:
    return ~t.finite


def _base_too_low(t: TerminationInputs) -> Array:
    return t.base_height < t.height_ratio * t.standing_height


def _tilted(t: TerminationInputs) -> Array:
    return t.gravity[:, 2] > t.gravity_z


TERMINATION_TERMS: dict[str, Callable[[TerminationInputs], Array]] = {
    "non_finite": _non_finite,
    "base_too_low": _base_too_low,
    "tilted": _tilted,
}
DEFAULT_TERMINATIONS = ("non_finite", "base_too_low", "tilted")


def compute_terminations(names: tuple[str, ...], inputs: TerminationInputs) -> dict[str, Array]:
    """Each named term's (N,) bool array, in the task's order."""
    return {k: TERMINATION_TERMS[k](inputs) for k in names}


def any_terminated(terms: dict[str, Array], n: int, like: Array | None = None) -> Array:
    """(N,) bool: some term fired, of the kind of `like` (numpy when None)."""
    xp = namespace(like)
    out = xp.zeros(n, dtype=xp.bool_)
    for v in terms.values():
        out |= v
    return out
