"""How scripts/test.sh's pytest-xdist workers share the suite (`--dist loadgroup`): each test
file is one unit, so its module fixtures run once; files that share a resource are one unit
together, so that resource is never used by two workers at once."""

from __future__ import annotations

import pytest

# Files that must run in one worker, one after another: a local Ray cluster each; the HIL
# bench calibration (a session fixture). Tests that use the `warp_kernels` fixture are one
# unit too ("warp"): MuJoCo Warp's kernel cache is compiled on first use.
SHARED = {
    "ray": ("src/serl_codesign/test/test_ray_jobs.py", "src/serl_codesign/test/test_replication.py"),
    "hil": ("src/wow_orin_hil/test/",),
}


def xdist_unit(path: str, fixtures: tuple[str, ...] = ()) -> str:
    """The unit a test file (its path from the repository root, the fixtures its tests use)
    runs in: a SHARED name, "warp", or itself."""
    if "warp_kernels" in fixtures:
        return "warp"
    return next((name for name, paths in SHARED.items() if path.startswith(paths)), path)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    fixtures: dict[str, tuple[str, ...]] = {}  # per file: every fixture its tests use
    for item in items:
        path = item.nodeid.split("::", 1)[0]
        fixtures[path] = fixtures.get(path, ()) + tuple(getattr(item, "fixturenames", ()))
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            path = item.nodeid.split("::", 1)[0]
            item.add_marker(pytest.mark.xdist_group(xdist_unit(path, fixtures[path])))
