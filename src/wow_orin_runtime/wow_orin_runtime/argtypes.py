"""argparse types for numeric command-line options: finite and inside a range, or refused.

Why: `float("nan")` and `float("inf")` parse, and NaN compares False with everything, so a
check such as `if rate <= 0` lets NaN through (a replay that never publishes, a recording
that never stops). A type from `number()` raises ArgumentTypeError, which argparse prints as
one line, `prog: error: argument --rate: must be ...`, with exit code 2, before anything
starts. The offending text is shown shortened (reprlib), never whole.
"""

from __future__ import annotations

import argparse
import math
import re
import reprlib
from collections.abc import Callable
from typing import NoReturn

_short = reprlib.Repr()
_short.maxstring = _short.maxother = 40
_short.maxlevel = 3  # a YAML alias bomb is a few levels of shared lists: never expanded
_short.maxlist = _short.maxtuple = _short.maxdict = _short.maxset = 4
_short.maxlong = 24


def short(value: object) -> str:
    """repr of an untrusted value, cut to at most 120 characters (the one helper every
    error message of the project uses for input it did not write)."""
    try:
        text = _short.repr(value)
    except Exception:  # noqa: BLE001 - a hostile object must not break the error path
        return f"<{type(value).__name__}>"
    return text if len(text) <= 120 else text[:117] + "..."


class ArgumentParser(argparse.ArgumentParser):
    """argparse whose refusals are one line, `prog: error: ... (see prog --help)`, exit 2
    (the stock parser prints its whole usage block first). Subcommands inherit it."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _describe(kind: type, lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> str:
    what = "an integer" if kind is int else "a finite number"
    fmt = (lambda v: str(int(v))) if kind is int else (lambda v: f"{v:g}")
    if lo is not None and hi is not None:
        return f"{what} in {'(' if lo_open else '['}{fmt(lo)}, {fmt(hi)}{')' if hi_open else ']'}"
    if lo is not None:
        return f"{what} {'>' if lo_open else '>='} {fmt(lo)}"
    if hi is not None:
        return f"{what} {'<' if hi_open else '<='} {fmt(hi)}"
    return what


def number(kind: type = float, lo: float | None = None, hi: float | None = None, *,
           lo_open: bool = False, hi_open: bool = False) -> Callable[[str], float]:
    """An argparse `type=`: `kind(text)`, finite, lo <= value <= hi (or < with *_open)."""
    want = _describe(kind, lo, hi, lo_open, hi_open)

    def parse(text: str) -> float:
        try:
            value = kind(text)
        except (TypeError, ValueError, OverflowError):
            raise argparse.ArgumentTypeError(f"must be {want}, got {short(text)}") from None
        ok = math.isfinite(value)
        if ok and lo is not None:
            ok = value > lo if lo_open else value >= lo
        if ok and hi is not None:
            ok = value < hi if hi_open else value <= hi
        if not ok:
            raise argparse.ArgumentTypeError(f"must be {want}, got {short(text)}")
        return value

    parse.__name__ = "integer" if kind is int else "number"
    return parse


def regex(text: str) -> re.Pattern[str]:
    """An argparse `type=` for a regular expression (`--exclude`): compiled, or one line."""
    try:
        return re.compile(text)
    except (re.error, RecursionError, OverflowError) as exc:
        raise argparse.ArgumentTypeError(f"not a valid regular expression {short(text)}: "
                                         f"{str(exc)[:80]}") from None
