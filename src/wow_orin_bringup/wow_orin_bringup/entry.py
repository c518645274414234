"""Console entry points: signals are held before the heavy imports (rclpy, mcap, torch), so
Ctrl-C or SIGTERM during start-up ends the process cleanly (see wow_orin_runtime.lifecycle)."""

from __future__ import annotations

from wow_orin_runtime.lifecycle import hold_signals


def record() -> int:
    hold_signals()
    from wow_orin_bringup.recorder import main

    return main()


def replay() -> int:
    hold_signals()
    from wow_orin_bringup.replay import main

    return main()


def demo() -> int:
    hold_signals()
    from wow_orin_bringup.demo import main

    return main()


def info() -> int:
    """Not a node, and quick: Ctrl-C ends it without a traceback (exit 130)."""
    try:
        from wow_orin_bringup.info import main

        return main()
    except KeyboardInterrupt:
        return 130
