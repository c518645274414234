"""How scripts/test.sh's pytest-xdist workers share the suite (`--dist loadgroup`): each test
file is one unit, so its module fixtures run once; files that share a resource are one unit
together, so that resource is never used by two workers at once."""

from __future__ import annotations

import pytest

# Files that must run in one worker, one after another: a local Ray cluster each; the HIL
# bench calibration (a session fixture); MuJoCo Warp's kernel cache, compiled on first use.
SHARED = {
    "ray": ("src/serl_codesign/test/test_ray_jobs.py", "src/serl_codesign/test/test_replication.py"),
    "hil": ("src/wow_orin_hil/test/",),
    "warp": ("src/serl_codesign/test/test_warp_parity.py", "src/wow_orin_sim/test/test_warp_engine.py"),
}


def xdist_unit(path: str) -> str:
    """The unit a test file (path from the repository root) runs in: a SHARED name, or itself."""
    return next((name for name, paths in SHARED.items() if path.startswith(paths)), path)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            path = item.nodeid.split("::", 1)[0]
            item.add_marker(pytest.mark.xdist_group(xdist_unit(path)))
