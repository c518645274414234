"""Reuse the workspace fixtures (tests/conftest.py) for this package's tests."""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import pytest

_ROOT_CONFTEST = Path(__file__).resolve().parents[3] / "tests" / "conftest.py"
_spec = importlib.util.spec_from_file_location("_wow_orin_root_conftest", _ROOT_CONFTEST)
_root = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_root)

installed_exe = _root.installed_exe
ros_env = _root.ros_env
warp_kernels = _root.warp_kernels


@pytest.fixture(scope="module")
def ros_env_module(request) -> dict[str, str]:
    """`ros_env` for a whole test module (one node process shared by its tests): own
    ROS_DOMAIN_ID, discovery on localhost, applied to this process too."""
    with pytest.MonkeyPatch.context() as mp:
        for k, v in _root.ros_variables(request.node.nodeid, first_domain=101).items():
            mp.setenv(k, v)
        yield dict(os.environ)


@pytest.fixture(scope="session")
def sim_node_exe() -> str:
    """The installed `sim_node` executable (what `ros2 run wow_orin_sim sim_node` runs)."""
    return installed_exe("wow_orin_sim", "sim_node")
