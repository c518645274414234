"""Shared test fixtures: installed executables, an isolated ROS 2 environment per test, and
MuJoCo Warp's kernels compiled once per run."""

from __future__ import annotations

import os
import signal
import time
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


MAX_DOMAIN_ID = 232  # Fast DDS on Linux: the highest id whose ports stay below 65536


def worker_domain(domain: int) -> int:
    """`domain` moved to this pytest-xdist worker's share of the ids: worker w of n keeps the
    ids equal to w modulo n, so tests running side by side in two workers never share a
    domain (within a worker, tests run one after another). Unchanged without xdist."""
    n = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    w = int(os.environ.get("PYTEST_XDIST_WORKER", "gw0").removeprefix("gw"))
    moved = domain - domain % n + w
    return moved if moved <= MAX_DOMAIN_ID else moved - n


def ros_domain_id(key: str, first: int = 1, span: int = 100) -> int:
    """The ROS_DOMAIN_ID of a test (or module) named `key`: first .. first+span-1 by its
    hash, then `worker_domain`."""
    return worker_domain(first + zlib.crc32(key.encode()) % span)


def ros_variables(nodeid: str, first_domain: int = 1) -> dict[str, str]:
    """An isolated ROS 2 environment for one test (or module): its own ROS_DOMAIN_ID from
    `first_domain` .. +99, so tests cannot hear each other, and DDS discovery on localhost."""
    return {
        "ROS_DOMAIN_ID": str(ros_domain_id(nodeid, first_domain)),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"),
        "PYTHONUNBUFFERED": "1",
    }


@pytest.fixture
def ros_env(request, monkeypatch) -> dict[str, str]:
    """Environment for nodes started by this test (`ros_variables`), also applied to this
    process so an rclpy client created in the test joins the same domain."""
    for k, v in ros_variables(request.node.nodeid).items():
        monkeypatch.setenv(k, v)
    return dict(os.environ)


def wait_signals_held(pid: int, timeout: float = 20.0) -> None:
    """Wait until process `pid` catches SIGTERM (Python leaves it at the default): the
    entry point's hold_signals() has run, and the heavy imports are still ahead. A signal
    sent now lands in the start-up on every machine, however loaded."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            status = Path(f"/proc/{pid}/status").read_text()
        except OSError:
            return  # already gone: the caller sees its exit code
        caught = int(next(ln.split()[1] for ln in status.splitlines() if ln.startswith("SigCgt:")), 16)
        if caught >> (signal.SIGTERM - 1) & 1:
            return
        time.sleep(0.005)
    raise AssertionError(f"process {pid} never held SIGTERM")


@pytest.fixture(scope="session")
def warp_kernels() -> float:
    """MuJoCo Warp's kernels compiled (or loaded from Warp's kernel cache) once per pytest run,
    on Warp's CPU device: one robot stepped once. Returns the seconds it took (about 50 s the
    first time on a machine, seconds once the cache holds them)."""
    import numpy as np

    from wow_orin_sim.backends import make_engine
    from wow_orin_sim.config import EngineConfig

    t0 = time.time()
    engine = make_engine(np.array([[0.33, 0.34]]), EngineConfig(backend="warp", device="cpu"))
    engine.step(engine.default_pose)
    engine.close()
    return time.time() - t0
