"""Console entry points: signals are held before the heavy imports (MuJoCo, rclpy, torch),
so Ctrl-C during start-up ends the process cleanly (see wow_orin_runtime.lifecycle)."""

from __future__ import annotations

import faulthandler
import signal

from wow_orin_runtime.lifecycle import hold_signals


def hil() -> int:
    hold_signals()
    # `kill -USR1 PID` prints every thread's stack to stderr: the one look inside a run that
    # hangs (its harness asks for it before it gives up on the run).
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    from wow_orin_hil.cli import main

    return main()


def hil_plant() -> int:
    hold_signals()
    from wow_orin_hil.plant_node import main

    return main()
