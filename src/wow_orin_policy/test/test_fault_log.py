"""policy_node's fault log: a new fault at once, a repeated one only every `every_s`, and a
fault that clears and comes back after that is logged again."""

from __future__ import annotations

from wow_orin_policy.fault_log import ThrottledFaultLog


def test_a_repeated_fault_is_logged_again_only_after_the_interval() -> None:
    lines: list[str] = []
    log = ThrottledFaultLog(lines.append, every_s=5.0)
    for k in range(100):  # 50 Hz for 2 s: one line
        log("stale /imu/data", k * 0.02)
    assert lines == ["stale /imu/data"]
    assert log("stale /imu/data", 5.0)  # the interval passed
    assert lines == ["stale /imu/data"] * 2


def test_a_new_fault_is_logged_at_once_beside_a_throttled_one() -> None:
    lines: list[str] = []
    log = ThrottledFaultLog(lines.append, every_s=5.0)
    log("stale /imu/data", 0.0)
    log("tilt 0.9 rad", 0.1)
    log("stale /imu/data", 0.2)
    assert lines == ["stale /imu/data", "tilt 0.9 rad"]


def test_old_faults_are_forgotten_so_the_table_stays_small() -> None:
    log = ThrottledFaultLog(lambda _: None, every_s=5.0)
    for k in range(1000):  # a fault text that changes every time (an age in it)
        log(f"stale for {k} s", float(k))
    assert len(log.last) <= 6
