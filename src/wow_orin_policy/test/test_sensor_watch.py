"""The steady-clock sensor check: real silence damps, this node's own stall does not, and a
node that is always late is still judged."""

from __future__ import annotations

import math

from wow_orin_policy.sensor_watch import STALL_S, STEADY_WATCH_S, SteadySensorWatch

TIMEOUT = 1.0


def watch_until(w: SteadySensorWatch, t: float, rx: float) -> float:
    """Check every STEADY_WATCH_S from 0 until `t` with the newest sample at `rx`."""
    now = 0.0
    while now < t:
        assert w.check(now, {"/joint_states": rx}) == ""
        now += STEADY_WATCH_S
    return now


def test_silence_past_the_timeout_is_a_fault_naming_the_topic() -> None:
    w = SteadySensorWatch(TIMEOUT)
    now = watch_until(w, TIMEOUT, rx=0.0)
    fault = w.check(now + STEADY_WATCH_S, {"/joint_states": 0.0, "/imu/data": now}, " (hint)")
    assert fault.startswith("stale /joint_states: nothing for 1.") and fault.endswith("(hint)")


def test_a_topic_never_heard_is_not_judged_here() -> None:
    w = SteadySensorWatch(TIMEOUT)
    assert w.check(10.0, {"/imu/data": -math.inf}) == ""


def test_after_its_own_stall_the_node_reads_its_queue_before_judging() -> None:
    """Held up 1.5 s: every check within the grace window after waking is silent, however
    many timers fire before the queued samples are read (the loop-3 failure: two timers)."""
    w = SteadySensorWatch(TIMEOUT)
    now = watch_until(w, 0.5, rx=0.5)
    woke = now + 1.5
    for k in range(3):  # the overdue steady timer, then the control timer, ...
        assert w.check(woke + 0.001 * k, {"/joint_states": 0.5}) == ""
    # The queue is read: samples newer than the stall; the watch goes on judging.
    rx = woke + 0.01
    t, faults = woke + STALL_S, []
    while t < rx + TIMEOUT + 0.2:  # then silence again, checked on time: judged as usual
        faults.append((t, w.check(t, {"/joint_states": rx})))
        t += STEADY_WATCH_S
    first = next(t for t, f in faults if f)
    assert rx + TIMEOUT < first <= rx + TIMEOUT + STEADY_WATCH_S + 1e-9


def test_a_stall_with_no_samples_after_it_damps_after_the_grace() -> None:
    w = SteadySensorWatch(TIMEOUT)
    now = watch_until(w, 0.5, rx=0.5)
    woke = now + 1.5
    assert w.check(woke, {"/joint_states": 0.5}) == ""
    assert w.check(woke + STALL_S, {"/joint_states": 0.5}) == ""  # its whole timeout to be heard again
    assert "stale" in w.check(woke + TIMEOUT, {"/joint_states": 0.5})


def test_a_node_that_is_always_late_is_still_judged() -> None:
    """Checks 0.3 s apart (each one a 'stall'): the grace (one timeout) is given once, never
    twice in a row, so silence is reported on the first check after it ends."""
    w = SteadySensorWatch(TIMEOUT)
    assert w.check(0.0, {"/joint_states": 0.0}) == ""
    faults = [w.check(1.2 + 0.3 * k, {"/joint_states": 0.0}) for k in range(6)]  # 1.2 .. 2.7 s
    assert not any(faults[:4]) and "stale" in faults[4]  # the grace ran from 1.2 to 2.2 s
    assert sum(bool(f) for f in faults) == 1  # the next check is a stall given its grace again
