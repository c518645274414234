"""Fixtures for wow_orin_hw tests (same idea as tests/conftest.py, which pytest does not
apply under src/): each test gets its own ROS_DOMAIN_ID, DDS discovery on localhost."""

from __future__ import annotations

import pytest
from hw_harness import domain_env


@pytest.fixture
def ros_env(request, monkeypatch) -> dict[str, str]:
    """Environment for nodes started by this test, also applied to this process."""
    env = domain_env(request.node.nodeid)
    for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "PYTHONUNBUFFERED"):
        monkeypatch.setenv(k, env[k])
    return env
