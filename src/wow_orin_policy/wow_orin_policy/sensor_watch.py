"""Sensor silence on the steady clock, with a guard against this node's own stalls.

Under use_sim_time a dead sim stops /clock, so the node-clock age check never fires; this
one runs on wall time with a wider bound (a slow sim's pauses are shorter than it). A node
that was itself held up (CPU starvation, SIGSTOP) wakes to its overdue timers before the
samples queued meanwhile are read; judging then would call its own absence sensor silence.
So after a stall the sensors get one whole timeout to be heard again (on a loaded 2-core
machine the middleware's own threads, stopped too, took more than 0.2 s to hand the queue
over), once: a node that is always late is judged when that window ends and still damps.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

STEADY_WATCH_S = 0.05  # how often sensor age is checked on the steady clock
STALL_S = 4 * STEADY_WATCH_S  # no check for this long: this node itself was held up


class SteadySensorWatch:
    def __init__(self, timeout_s: float) -> None:
        self.timeout_s = timeout_s
        self._checked = -math.inf  # steady time of the previous check
        self._skipped = False  # the previous stall was given its grace
        self._grace_until = -math.inf

    def check(self, now: float, received: Mapping[str, float], hint: str = "") -> str:
        """The fault (empty if none) at steady time `now`; `received`: per topic the steady
        time of its newest sample (-inf: none yet, not judged here)."""
        stalled = self._checked != -math.inf and now - self._checked > STALL_S
        self._checked = now
        if stalled and not self._skipped:
            self._skipped = True
            self._grace_until = now + max(STALL_S, self.timeout_s)
            return ""
        if now < self._grace_until:
            return ""  # the samples queued during the stall are being read
        self._skipped = False
        for topic, rx in received.items():
            if rx != -math.inf and now - rx > self.timeout_s:
                return (f"stale {topic}: nothing for {now - rx:.3f} s of wall time "
                        f"(sensor_timeout_steady {self.timeout_s:g} s){hint}")
        return ""
