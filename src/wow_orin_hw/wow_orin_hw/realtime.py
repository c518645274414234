"""Keep the CPUs out of deep idle states while the driver runs (Linux PM QoS).

The driver sleeps in poll() for every motor reply. Each wake-up from a deep idle state
(or, in a VM, from a halted vCPU) costs tens of microseconds of kernel time on the
driver's thread, several times the driver's own work. Writing a latency bound to
/dev/cpu_dma_latency and holding the file open is the standard real-time remedy (cyclictest
does the same); closing the file, or the process ending, releases it.
"""

from __future__ import annotations

import os
import struct

DEVICE = "/dev/cpu_dma_latency"


class CpuLatencyHold:
    """Holds a CPU wake-up latency bound in microseconds; `status` says what took effect.

    A negative bound leaves the system as it is. Without permission (not root, no udev
    rule), or without the device, the hold is simply not in effect: the driver works the
    same, only with more CPU per cycle."""

    def __init__(self, latency_us: int, device: str = DEVICE) -> None:
        self._fd: int | None = None
        if latency_us < 0:
            self.status = "not requested"
            return
        try:
            fd = os.open(device, os.O_WRONLY)
        except OSError as e:
            self.status = f"not held: {device}: {e.strerror}"
            return
        try:
            os.write(fd, struct.pack("i", latency_us))
        except OSError as e:
            os.close(fd)
            self.status = f"not held: {device}: {e.strerror}"
            return
        self._fd = fd
        self.status = f"{latency_us} us held"

    @property
    def held(self) -> bool:
        return self._fd is not None

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
            self.status = "released"

    def __enter__(self) -> CpuLatencyHold:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()
