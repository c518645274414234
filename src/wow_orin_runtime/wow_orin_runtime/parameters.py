"""Typed, bounded node parameters: a wrong value is one line naming the parameter (exit 2),
never an rclpy traceback, and never the untrusted value printed whole."""

from __future__ import annotations

import math
from typing import Any

from wow_orin_runtime.argtypes import short
from wow_orin_runtime.lifecycle import ParameterError


def _number(name: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ParameterError(f"parameter {name!r} must be a number, got {short(v)}")
    if not math.isfinite(v):
        raise ParameterError(f"parameter {name!r} must be finite, got {short(v)}")
    return float(v)


def check_range(name: str, v: float, lo: float | None = None, hi: float | None = None,
                lo_open: bool = False) -> float:
    """`v` inside [lo, hi] (or (lo, hi] with `lo_open`), else a ParameterError naming `name`."""
    if (lo is not None and (v <= lo if lo_open else v < lo)) or (hi is not None and v > hi):
        left = "(" if lo_open else "["
        bounds = f"{left}{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}]"
        raise ParameterError(f"parameter {name!r} must be in {bounds}, got {v:g}")
    return v


def declare(node: Any, name: str, default: Any, kind: type, desc: str, *, lo: float | None = None,
            hi: float | None = None, lo_open: bool = False, choices: tuple[str, ...] = ()) -> Any:
    """Declare `name` (dynamic typing, so the check below is the one that speaks) and return its
    value as `kind` (bool, int, float, str, or list: a list of floats), checked against the
    bounds (every element for a list) or `choices`."""
    from rcl_interfaces.msg import ParameterDescriptor

    node.declare_parameter(name, default, ParameterDescriptor(description=desc, dynamic_typing=True))
    v = node.get_parameter(name).value
    if kind is list:
        if not isinstance(v, list | tuple) and type(v).__name__ != "ndarray":
            raise ParameterError(f"parameter {name!r} must be a list of numbers, got {short(v)}")
        return [check_range(name, _number(name, x), lo, hi, lo_open) for x in v]
    if kind is float or kind is int:
        x = _number(name, v)
        if kind is int and (isinstance(v, float) or x != int(x)):
            raise ParameterError(f"parameter {name!r} must be an integer, got {short(v)}")
        check_range(name, x, lo, hi, lo_open)
        return int(x) if kind is int else x
    if not isinstance(v, kind):
        raise ParameterError(f"parameter {name!r} must be {kind.__name__}, got {short(v)}")
    if choices and v not in choices:
        raise ParameterError(f"parameter {name!r} must be one of {', '.join(choices)}; got {short(v)}")
    return v
