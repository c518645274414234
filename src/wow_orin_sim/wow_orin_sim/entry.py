"""Console entry points: signals are held before the node's heavy imports (MuJoCo, rclpy),
so Ctrl-C during start-up ends the process cleanly (see wow_orin_runtime.lifecycle)."""

from __future__ import annotations

from wow_orin_runtime.lifecycle import hold_signals


def sim_node() -> int:
    hold_signals()
    from wow_orin_sim.sim_node import main

    return main()
