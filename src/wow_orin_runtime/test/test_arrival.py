"""A command's age counts from its arrival at the node, not from its callback."""

import time

import pytest

from wow_orin_runtime.arrival import arrival_age_s


def test_a_message_handled_late_is_as_old_as_its_arrival() -> None:
    received = time.time_ns() - 1_400_000_000  # queued 1.4 s behind a starved executor
    assert arrival_age_s({"received_timestamp": received}) == pytest.approx(1.4, abs=0.05)


def test_a_clock_stepped_back_counts_as_just_arrived() -> None:
    assert arrival_age_s({"received_timestamp": 2_000}, wall_now_ns=1_000) == 0.0


@pytest.mark.parametrize("info", [None, {}, {"received_timestamp": 0}, {"received_timestamp": "x"}])
def test_no_stamp_is_age_zero(info) -> None:
    assert arrival_age_s(info) == 0.0
