"""`wow-orin-hil --profile`: the demo's profile table, its length and its own pure-sim cache
entry; the fault latency's cycle count (no nodes)."""

from __future__ import annotations

from types import SimpleNamespace

from wow_orin_bringup import profiles
from wow_orin_hil.cli import bundle_key, parse
from wow_orin_hil.driver import hil_profile
from wow_orin_hil.faults import FaultSpec, fault_took_effect, visits, watchdog_start


def test_the_full_profile_is_the_demos_and_sets_the_duration() -> None:
    a = parse(["--profile", "full", "--duration", "5"])
    assert a.duration == profiles.full().total_s
    p = hil_profile(a)
    assert p == profiles.full()
    assert [ph.name for ph in p.phases][-1] == "stand_60s" and p.push_times()


def test_the_default_stays_the_short_profile_over_duration() -> None:
    a = parse(["--duration", "8", "--speed", "0.3"])
    assert a.profile == "short"
    assert hil_profile(a) == profiles.short(8.0, 0.3, 0.3)


def test_each_profile_has_its_own_pure_sim_figures(tmp_path) -> None:
    bundle = SimpleNamespace(path=tmp_path)
    (tmp_path / "design.json").write_text("{}")
    short, full = parse(["--duration", "91"]), parse(["--profile", "full"])
    assert bundle_key(bundle, short) != bundle_key(bundle, full)


def test_a_retry_is_not_a_cycle_of_the_fault_latency() -> None:
    """Bus order 0, 1, 2 per cycle; on a loaded machine motor 0 answered late once and was
    retried (0, 0): four cycles within (0.25, 1.5], not the five packets to motor 0."""
    order = [0, 1, 2, 0, 0, 1, 2, 0, 1, 2, 0, 1, 2, 0, 1, 2]
    packets = [(0.1 * k, mid) for k, mid in enumerate(order)]
    assert sum(1 for t, mid in packets if mid == 0 and 0.25 < t <= 1.5) == 5
    assert visits(packets, 0, 0.25, 1.5) == 4
    assert visits(packets, 1, 0.0, 1.5) == 5
    assert visits(packets, 0, 1.5, 2.0) == 0


def test_the_bus_cycle_bound_counts_a_late_reply_per_attempt_before_the_injection() -> None:
    """6 failed cycles trip; + the cycle in progress, + one late pre-injection reply per
    attempt (1 + retries), + the damping packet's cycle."""
    hw = {"rate_hz": 200.0, "max_consecutive_failures": 6, "watchdog_timeout_s": 1.0}
    assert FaultSpec("no_reply").bound(hw, 0.02, 0.25, retries=1) == 10
    assert FaultSpec("crc_burst").bound(hw, 0.02, 0.25, retries=0) == 9
    assert FaultSpec("overheat").bound(hw, 0.02, 0.25, retries=1) == 5  # a late reply per attempt too
    assert FaultSpec("policy_killed").bound(hw, 0.02, 0.25, retries=1) == 4  # cycles past the watchdog deadline
    assert FaultSpec("policy_killed").unit == "cycles"


def test_cycles_count_from_when_the_fault_met_the_motor() -> None:
    """Injected at 1.0 s by a process that took until 1.03 s to apply it: the motor still
    answered at 1.01 and 1.02 (no fault in effect), so the count starts at 1.02; packets
    from before the injection (n <= 5) and after the fault (a burst that ended) don't move it."""
    def pkt(n: int, t: float, faulted: bool) -> dict:
        return {"n": n, "t": t, "faulted": faulted}
    hist = [pkt(4, 0.98, False), pkt(5, 0.99, False), pkt(6, 1.01, False), pkt(7, 1.02, False),
            pkt(8, 1.03, True), pkt(9, 1.04, True), pkt(10, 1.05, False)]
    assert fault_took_effect(hist, 5, 1.0) == 1.02
    assert fault_took_effect(hist[:2] + hist[4:], 5, 1.0) == 1.0  # met at once: the call
    assert fault_took_effect([], 5, 1.0) == 1.0


def _bus(targets: list[tuple[float, float]], until: float, period: float = 0.005) -> list[tuple[float, float]]:
    """One motor's packets every `period` up to `until`, each carrying the newest of
    `targets` (time it was first sent, target) at its time."""
    out, t = [], targets[0][0]
    while t <= until:
        out.append((round(t, 4), [q for t0, q in targets if t0 <= t + 1e-9][-1]))
        t += period
    return out


def test_the_watchdog_counts_from_the_newest_command_that_reached_the_bus() -> None:
    """Commands every 20 ms; policy_node killed after its last one, 1.04, reached this
    process. hw_node's packets show what it heard: the newest target on the bus."""
    heard = [(1.00, 5.0), (1.02, 5.4), (1.04, 5.8)]
    # It heard them all (each sent a cycle after this process's stamp): the newest counts.
    assert watchdog_start(heard, _bus([(1.005, 5.0), (1.025, 5.4), (1.045, 5.8)], 2.0), 0.02) == 1.04
    # hw_node heard the last one first, and sent it before this process's stamp: the same.
    assert watchdog_start(heard, _bus([(0.995, 5.0), (1.015, 5.4), (1.035, 5.8)], 2.0), 0.02) == 1.04
    # The SIGKILL cut the last publication short: hw_node never sent 5.8; it counts from 1.02.
    assert watchdog_start(heard, _bus([(1.005, 5.0), (1.025, 5.4)], 2.0), 0.02) == 1.02
    # No target on the bus at all (another unit, a moved table): this process's newest stamp.
    assert watchdog_start(heard, _bus([(1.005, 9.0)], 2.0), 0.02) == 1.04
    assert watchdog_start([], [], 0.02) == float("-inf")


def test_a_stride_ago_the_same_angle_is_not_a_delivery() -> None:
    """The gait returns to 5.8 every stride: a packet 0.5 s before the command's stamp is
    not hw_node sending it."""
    heard = [(1.50, 5.4), (1.52, 5.8)]
    bus = _bus([(0.995, 5.8), (1.2, 5.0), (1.505, 5.4)], 2.5)
    assert watchdog_start(heard, bus, 0.02) == 1.50


def test_only_motor_faults_have_a_motor() -> None:
    assert FaultSpec.parse("no_reply:bus0/2").at_motor
    assert not FaultSpec.parse("policy_killed").at_motor
    assert not FaultSpec.parse("imu_silent").at_motor
