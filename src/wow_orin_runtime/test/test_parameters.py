"""Typed, bounded parameters: every wrong value is one ParameterError naming the parameter."""

from __future__ import annotations

import pytest
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter

from wow_orin_runtime.lifecycle import ParameterError
from wow_orin_runtime.parameters import declare, short


@pytest.fixture
def make_node():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    nodes = []

    def make(**overrides):
        params = [Parameter(k, value=v) for k, v in overrides.items()]
        node = Node("param_test", context=ctx, parameter_overrides=params)
        nodes.append(node)
        return node

    yield make
    for n in nodes:
        n.destroy_node()
    ctx.shutdown()


def test_defaults_and_good_values_pass(make_node) -> None:
    node = make_node(rate=250, gains=[1.0, 2.5])
    assert declare(node, "rate", 100.0, float, "Hz", lo=0, lo_open=True) == 250.0
    assert declare(node, "gains", [0.0], list, "gains", lo=0) == [1.0, 2.5]
    assert declare(node, "mode", "passive", str, "mode", choices=("passive", "active")) == "passive"
    assert declare(node, "count", 3, int, "n", lo=1) == 3


@pytest.mark.parametrize(("value", "kind", "bounds", "reason"), [
    (0.0, float, {"lo": 0, "lo_open": True}, r"'p' must be in \(0, inf\], got 0"),
    (float("nan"), float, {}, "'p' must be finite"),
    ("fast", float, {}, "'p' must be a number"),
    (True, float, {}, "'p' must be a number"),
    (1e9, float, {"hi": 1.0}, r"must be in \[-inf, 1\]"),
    ([1.0, -2.0], list, {"lo": 0}, r"must be in \[0, inf\], got -2"),
    ("x", list, {}, "must be a list of numbers"),
    (2.5, int, {}, "must be an integer"),
    ("bogus", str, {"choices": ("a", "b")}, "must be one of a, b"),
])
def test_bad_values_are_one_clear_error(make_node, value, kind, bounds, reason) -> None:
    node = make_node(p=value)
    default = {float: 1.0, list: [1.0], int: 1, str: "a"}[kind]
    with pytest.raises(ParameterError, match=reason):
        declare(node, "p", default, kind, "test", **bounds)


def test_error_messages_never_hold_a_huge_value_whole() -> None:
    assert len(short("x" * 100_000)) < 80
    assert len(short(list(range(100_000)))) < 80
