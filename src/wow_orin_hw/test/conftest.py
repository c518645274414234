"""Fixtures for wow_orin_hw tests: isolated ROS 2 domain per test, installed executables.

Same idea as tests/conftest.py (which pytest does not apply under src/): each test gets
its own ROS_DOMAIN_ID and DDS discovery stays on localhost.
"""

from __future__ import annotations

import os
import zlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
INSTALL = ROOT / "install"


def installed_exe(exe: str, pkg: str = "wow_orin_hw") -> str:
    """Path of a node executable as `ros2 run <pkg> <exe>` would run it."""
    path = INSTALL / pkg / "lib" / pkg / exe
    if not path.exists():
        pytest.fail(f"{path} missing: run scripts/setup.sh (colcon build) first")
    return str(path)


def domain_env(nodeid: str) -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(1 + zlib.crc32(nodeid.encode()) % 100)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE",
                                                          "LOCALHOST")
    env["PYTHONUNBUFFERED"] = "1"
    return env


@pytest.fixture
def ros_env(request, monkeypatch) -> dict[str, str]:
    """Environment for nodes started by this test, also applied to this process."""
    env = domain_env(request.node.nodeid)
    for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "PYTHONUNBUFFERED"):
        monkeypatch.setenv(k, env[k])
    return env
