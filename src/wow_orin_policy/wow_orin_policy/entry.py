"""Console entry points: signals are held before the node's heavy imports (torch, rclpy),
so Ctrl-C during start-up ends the process cleanly (see wow_orin_runtime.lifecycle)."""

from __future__ import annotations

from wow_orin_runtime.lifecycle import hold_signals


def policy_node() -> int:
    hold_signals()
    from wow_orin_policy.policy_node import main

    return main()
