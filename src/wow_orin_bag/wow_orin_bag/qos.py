"""QoS profiles <-> rosbag2 `offered_qos_profiles` dicts, and the recorder/player adaptation.

rosbag2 (metadata version 9) stores each publisher's offered QoS with lowercase policy names;
the recorder subscribes with a profile compatible with every publisher, and the player offers
what the original publishers offered, so a latched (transient-local) topic stays latched.
"""

from __future__ import annotations

from enum import Enum
from typing import Any

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

INFINITE_NS = 2**63 - 1


def _time(d: Duration) -> dict[str, int]:
    sec, nsec = divmod(min(int(d.nanoseconds), INFINITE_NS), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def qos_to_dict(qos: QoSProfile) -> dict[str, Any]:
    """One offered profile as rosbag2 v9 writes it."""
    return {
        "history": qos.history.name.lower(),
        "depth": int(qos.depth),
        "reliability": qos.reliability.name.lower(),
        "durability": qos.durability.name.lower(),
        "deadline": _time(qos.deadline),
        "lifespan": _time(qos.lifespan),
        "liveliness": qos.liveliness.name.lower(),
        "liveliness_lease_duration": _time(qos.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(qos.avoid_ros_namespace_conventions),
    }


def _policy(enum: type[Enum], value: Any, default: Any) -> Any:
    """A policy from a recorded name or number; anything else (from an untrusted bag) is the
    default, and is never formatted (a YAML alias bomb would expand)."""
    try:
        if isinstance(value, int) and not isinstance(value, bool):
            return enum(value)
        if isinstance(value, str) and len(value) < 64:
            return enum[value.upper()]
    except (KeyError, ValueError):
        pass
    return default


def subscription_qos(offered: list[QoSProfile], depth: int) -> QoSProfile:
    """Profile matching all publishers: reliable/transient-local only if every one offers it."""
    reliable = bool(offered) and all(
        q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
    latched = bool(offered) and all(
        q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def publisher_qos(profiles: list[dict[str, Any]], depth: int = 1000) -> QoSProfile:
    """Replay profile from recorded offers: reliable unless a recorded publisher was not."""
    reliabilities = [_policy(ReliabilityPolicy, p.get("reliability"), None) for p in profiles]
    durabilities = [_policy(DurabilityPolicy, p.get("durability"), None) for p in profiles]
    best_effort = any(r == ReliabilityPolicy.BEST_EFFORT for r in reliabilities)
    latched = bool(durabilities) and all(
        d == DurabilityPolicy.TRANSIENT_LOCAL for d in durabilities)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        liveliness=LivelinessPolicy.AUTOMATIC,
    )
