"""Reuse the workspace's Warp fixture (tests/conftest.py) for this package's tests."""

from __future__ import annotations

import importlib.util
from pathlib import Path

_ROOT_CONFTEST = Path(__file__).resolve().parents[3] / "tests" / "conftest.py"
_spec = importlib.util.spec_from_file_location("_wow_orin_root_conftest_serl", _ROOT_CONFTEST)
_root = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_root)

warp_kernels = _root.warp_kernels
