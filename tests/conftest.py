"""Shared test fixtures: installed executables and an isolated ROS 2 environment per test."""

from __future__ import annotations

import os
import zlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
INSTALL = ROOT / "install"


def installed_exe(pkg: str, exe: str) -> str:
    """Path of a node executable as `ros2 run <pkg> <exe>` would run it."""
    path = INSTALL / pkg / "lib" / pkg / exe
    if not path.exists():
        pytest.fail(f"{path} missing: run scripts/setup.sh (colcon build) first")
    return str(path)


@pytest.fixture
def ros_env(request, monkeypatch) -> dict[str, str]:
    """Environment for nodes started by this test: its own ROS_DOMAIN_ID (so tests cannot
    hear each other), DDS discovery kept on localhost. Also applied to this process, so an
    rclpy client created in the test joins the same domain."""
    domain = 1 + zlib.crc32(request.node.nodeid.encode()) % 100
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE",
                       os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"))
    monkeypatch.setenv("PYTHONUNBUFFERED", "1")
    return dict(os.environ)
