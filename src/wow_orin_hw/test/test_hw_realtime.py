"""The PM QoS hold of the hw node: what it writes, when it is released, and what happens
without the device or permission (the node runs on, the status says so)."""

import os
import struct
from pathlib import Path

import pytest

from wow_orin_hw.realtime import DEVICE, CpuLatencyHold


def test_writes_the_bound_as_a_32_bit_integer_and_releases(tmp_path: Path):
    dev = tmp_path / "cpu_dma_latency"
    dev.write_bytes(b"")
    with CpuLatencyHold(7, str(dev)) as hold:
        assert hold.held and hold.status == "7 us held"
        assert struct.unpack("i", dev.read_bytes()) == (7,)
    assert not hold.held and hold.status == "released"


def test_negative_leaves_the_system_alone(tmp_path: Path):
    dev = tmp_path / "cpu_dma_latency"
    hold = CpuLatencyHold(-1, str(dev))
    assert not hold.held and hold.status == "not requested" and not dev.exists()


def test_missing_device_is_reported_not_raised(tmp_path: Path):
    hold = CpuLatencyHold(0, str(tmp_path / "absent"))
    assert not hold.held and hold.status.startswith("not held:") and "absent" in hold.status


@pytest.mark.skipif(not (os.path.exists(DEVICE) and os.access(DEVICE, os.W_OK)),
                    reason=f"{DEVICE} not writable here (needs root or a udev rule)")
def test_the_kernel_applies_the_bound_while_held():
    def current() -> int:
        fd = os.open(DEVICE, os.O_RDONLY)
        try:
            return struct.unpack("i", os.read(fd, 4))[0]
        finally:
            os.close(fd)

    with CpuLatencyHold(0):
        assert current() == 0
