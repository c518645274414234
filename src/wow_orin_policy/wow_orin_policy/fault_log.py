"""Every fault reaches the log, not only /diagnostics, without flooding it: a new fault at
once, the same one again after `every_s`. The caller passes the steady clock, so a stopped
/clock cannot silence it."""

from __future__ import annotations

import math
from collections.abc import Callable


class ThrottledFaultLog:
    def __init__(self, emit: Callable[[str], None], every_s: float = 5.0) -> None:
        self.emit = emit
        self.every_s = every_s
        self.last: dict[str, float] = {}  # fault text -> when it was last logged

    def __call__(self, text: str, now: float) -> bool:
        """Log `text` unless the same text was logged less than `every_s` ago; True if logged."""
        if now - self.last.get(text, -math.inf) < self.every_s:
            return False
        self.last = {k: v for k, v in self.last.items() if now - v < self.every_s}  # bounded
        self.last[text] = now
        self.emit(text)
        return True
