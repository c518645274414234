"""How long ago the middleware received a message. A watchdog counts a command's age from its
arrival, not from when the executor got to the callback: a starved executor thread that hands
over a command queued before its publisher died would otherwise restart the count, and a dead
policy would be judged alive for as long as the backlog lasts."""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any


def arrival_age_s(info: Mapping[str, Any] | None, wall_now_ns: int | None = None) -> float:
    """Seconds since DDS received the message: rclpy's MessageInfo `received_timestamp` (system
    clock, ns) against the system clock now. Never negative (a clock stepped back between the
    two reads counts as 0, as without the stamp); 0 where the middleware gives no stamp. A clock
    stepped forward makes the one message that spans the step look old: the safe side."""
    if not info:
        return 0.0
    stamp = info.get("received_timestamp")
    if not isinstance(stamp, int) or stamp <= 0:
        return 0.0
    now = time.time_ns() if wall_now_ns is None else wall_now_ns
    return max(0.0, (now - stamp) * 1e-9)
