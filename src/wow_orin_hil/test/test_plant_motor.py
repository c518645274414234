"""A plant motor's rotor moves no faster in wall time than the plant's joint did in sim time."""

from __future__ import annotations

import pytest

from wow_orin_hil.plant import PlantMotor


def motor() -> PlantMotor:
    m = PlantMotor(1, 9.1, 1e-5, 33.5)
    m.moved(0.0, 0.0, 0.0, now=0.0)
    return m


def test_a_step_spreads_over_its_span() -> None:
    m = motor()
    m.moved(1.0, 0.0, 0.005, now=1.0)
    m.advance(1.0025)
    assert m.q_r == pytest.approx(0.5)
    m.advance(1.010)
    assert m.q_r == pytest.approx(1.0)


def test_a_step_before_the_last_one_ended_keeps_the_speed() -> None:
    """Two 5 ms steps of 1 rad each, the second 2 ms after the first: the rotor reads 1 rad
    per 5 ms throughout, and ends 10 ms after the first step."""
    m = motor()
    m.moved(1.0, 0.0, 0.005, now=0.0)
    m.moved(2.0, 0.0, 0.005, now=0.002)
    assert m.q_r == pytest.approx(0.4)
    m.advance(0.007)
    assert m.q_r == pytest.approx(1.4)  # 0.2 rad/ms, never the 0.32 rad/ms of folding
    m.advance(0.010)
    assert m.q_r == pytest.approx(2.0)


def test_a_step_after_the_last_one_ended_starts_afresh() -> None:
    m = motor()
    m.moved(1.0, 0.0, 0.005, now=0.0)
    m.moved(2.0, 0.0, 0.005, now=0.020)
    assert m.motion == (1.0, 2.0, 0.020, 0.005)
