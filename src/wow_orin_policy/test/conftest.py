"""Reuse the workspace test helpers for this package's tests: the fixtures of tests/conftest.py
and tests/policy_util.py (bundles with a random student, hostile model files), which the
end-to-end policy node tests in tests/ share, so one copy serves both."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

_TESTS = Path(__file__).resolve().parents[3] / "tests"


def _load(name: str, file: Path):
    spec = importlib.util.spec_from_file_location(name, file)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_root = _load("_wow_orin_root_conftest", _TESTS / "conftest.py")
ros_env = _root.ros_env

# `from policy_util import ...` as in tests/ (where pytest puts that folder on sys.path).
if "policy_util" not in sys.modules:
    sys.modules["policy_util"] = _load("policy_util", _TESTS / "policy_util.py")
