"""Console entry points: signals are held before the heavy imports (rclpy, torch), so
Ctrl-C or SIGTERM during start-up ends the process cleanly (see wow_orin_runtime.lifecycle)."""

from __future__ import annotations

from wow_orin_runtime.lifecycle import hold_signals


def demo() -> int:
    hold_signals()
    from wow_orin_bringup.demo import main

    return main()
