"""The suite's two pytest-xdist workers (scripts/test.sh) never share a ROS domain, and the
files grouped into one worker (conftest.py's SHARED) exist, so a rename cannot silently let
two workers use one Ray cluster or one calibration at once."""

from __future__ import annotations

import importlib.util

import pytest
from conftest import MAX_DOMAIN_ID, ROOT, worker_domain


def _workspace_conftest():
    spec = importlib.util.spec_from_file_location("_wow_orin_workspace_conftest", ROOT / "conftest.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("workers", [1, 2, 3])
def test_workers_hold_disjoint_valid_domains(monkeypatch, workers: int) -> None:
    monkeypatch.setenv("PYTEST_XDIST_WORKER_COUNT", str(workers))
    held = []
    for w in range(workers):
        monkeypatch.setenv("PYTEST_XDIST_WORKER", f"gw{w}")
        ids = {worker_domain(d) for d in range(MAX_DOMAIN_ID + 1)}
        assert all(0 <= i <= MAX_DOMAIN_ID and i % workers == w for i in ids)
        held.append(ids)
    assert all(not (a & b) for i, a in enumerate(held) for b in held[i + 1:])


def test_without_xdist_the_domain_is_unchanged(monkeypatch) -> None:
    monkeypatch.delenv("PYTEST_XDIST_WORKER_COUNT", raising=False)
    monkeypatch.delenv("PYTEST_XDIST_WORKER", raising=False)
    assert [worker_domain(d) for d in range(MAX_DOMAIN_ID + 1)] == list(range(MAX_DOMAIN_ID + 1))


def test_shared_units_name_files_that_exist() -> None:
    ws = _workspace_conftest()
    for name, paths in ws.SHARED.items():
        for path in paths:
            assert (ROOT / path).exists(), f"{name}: {path}"
    assert ws.xdist_unit("src/wow_orin_hil/test/test_hil_faults.py") == "hil"
    assert ws.xdist_unit("src/serl_codesign/test/test_replication.py") == "ray"
    assert ws.xdist_unit("tests/test_demo.py") == "tests/test_demo.py"
    assert ws.xdist_unit("src/wow_orin_sim/test/test_warp_engine.py", ("tmp_path", "warp_kernels")) == "warp"
