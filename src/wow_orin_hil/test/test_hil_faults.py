"""Faults injected mid-stride end in damping, then idle, with no traceback, within the
bound each detector states (wow_orin_hil.faults), measured at the emulator."""

from __future__ import annotations

import json

import pytest
from hil_harness import run_hil


@pytest.mark.parametrize("fault", ["no_reply", "crc_burst", "overheat", "imu_silent",
                                   "policy_killed"])
def test_fault_mid_stride_damps_within_its_bound(tmp_path, bench, fault) -> None:
    cal, _ = bench
    r = run_hil(f"fault-{fault}", tmp_path, cal, "--duration", "2.5", "--stand-s", "0.5",
                "--fault", fault)
    f = r["fault"]
    assert f is not None and f["spec"] == fault, r
    assert r["outcome"] == "damped", r
    assert f["detected"], r
    # cycles or sim s, as the detector counts; the whole record when it misses
    assert f["measured"] <= f["bound"], json.dumps(f)
    assert not f.get("early"), json.dumps(f)  # the watchdog waited for its deadline
    assert r["ended_idle"], r
    assert r["tracebacks"] == [], r
