"""Helpers for the bag tests: processes with logs in files, message comparison."""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import sys
import time
from array import array
from pathlib import Path
from typing import Any

import numpy as np
from conftest import ros_domain_id, wait_signals_held, worker_domain

ROOT = Path(__file__).resolve().parents[1]
TESTS = Path(__file__).resolve().parent
BIN = ROOT / "install" / "wow_orin_bag" / "lib" / "wow_orin_bag"


# Domain ids of the bag tests: in the upper valid block (215-232), away from the 1-100 that
# tests/conftest.py's ros_env hands out, so other packages' tests running concurrently on
# this machine cannot publish into ours (seen: foreign /joint_states samples).
DOMAINS = {"published_bag": 215, "record_replay_record": 216, "replay_options": 217,
           "sigkill": 218, "sim_node": 219}


def isolated_env(key: str) -> dict[str, str]:
    """ros_env for module-scoped fixtures: own domain id, localhost discovery."""
    env = dict(os.environ)
    fixed = DOMAINS.get(key)
    domain = worker_domain(fixed) if fixed is not None else ros_domain_id(key, 220, 12)
    env["ROS_DOMAIN_ID"] = str(domain)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["PYTHONUNBUFFERED"] = "1"
    return env


class Proc:
    """A child process whose stdout/stderr go to files we can poll."""

    def __init__(self, cmd: list[str], env: dict[str, str], logdir: Path, name: str) -> None:
        self.out = logdir / f"{name}.out"
        self.err = logdir / f"{name}.err"
        self.p = subprocess.Popen(cmd, env=env, stdout=self.out.open("w"),
                                  stderr=self.err.open("w"), text=True)

    def text(self) -> str:
        return self.out.read_text() + self.err.read_text()

    def wait_text(self, needle: str, timeout: float = 20.0, count: int = 1) -> None:
        deadline = time.monotonic() + timeout
        while self.text().count(needle) < count:
            if self.p.poll() is not None or time.monotonic() > deadline:
                raise AssertionError(f"{needle!r} not seen (rc={self.p.poll()}):\n{self.text()}")
            time.sleep(0.02)

    def wait(self, timeout: float = 30.0) -> int:
        try:
            return self.p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.p.kill()
            raise AssertionError(f"process did not exit:\n{self.text()}") from None

    def stop(self, sig: int = signal.SIGINT, timeout: float = 60.0) -> int:
        if self.p.poll() is None:
            self.p.send_signal(sig)
        return self.wait(timeout)

    def kill(self) -> None:
        if self.p.poll() is None:
            self.p.kill()
            self.p.wait()


signals_held = wait_signals_held  # one helper for every signal test (tests/conftest.py)


def good_bag(path: Path, n: int = 60, compression: str = "zstd", chunk_bytes: int = 10_000) -> Path:
    """A complete bag of n JointState + n Imu messages (several chunks), closed."""
    from bag_messages import FACTORIES
    from rclpy.serialization import serialize_message

    from wow_orin_bag.bag_writer import BagWriter

    bag = BagWriter(path, compression=compression, chunk_bytes=chunk_bytes)
    bag.add_topic("/joint_states", "sensor_msgs/msg/JointState", [])
    bag.add_topic("/imu/data", "sensor_msgs/msg/Imu", [])
    for i in range(n):
        for topic, make in FACTORIES.items():
            bag.write(topic, 10**18 + i * 5_000_000, 10**18 + i * 5_000_000 - 1000,
                      serialize_message(make(i)))
    bag.close()
    return path


def record(args: list[str], env: dict[str, str], logdir: Path, name: str = "record") -> Proc:
    return Proc([str(BIN / "record"), "--status-interval", "0.5", *args], env, logdir, name)


def publisher(args: list[str], env: dict[str, str], logdir: Path, name: str = "pub") -> Proc:
    return Proc([sys.executable, str(TESTS / "bag_test_publisher.py"), *args], env, logdir, name)


def cli(exe: str, *args: str, env: dict[str, str] | None = None,
        timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(BIN / exe), *args], env=env, capture_output=True, text=True,
                          timeout=timeout)


def plain(obj: Any) -> Any:
    """Any decoded message (rclpy, rosbags, mcap-ros2) as nested dicts/lists of Python values."""
    if hasattr(obj, "get_fields_and_field_types"):
        return {f: plain(getattr(obj, f)) for f in obj.get_fields_and_field_types()}
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)
                if f.name != "__msgtype__"}
    slots = getattr(type(obj), "__slots__", None)
    if slots and not isinstance(obj, type | np.ndarray):  # mcap-ros2 dynamic classes
        return {k: plain(getattr(obj, k)) for k in slots if not k.startswith("_")}
    if hasattr(obj, "__dict__") and not isinstance(obj, type):
        return {k: plain(v) for k, v in vars(obj).items() if not k.startswith("_")}
    if isinstance(obj, list | tuple | array | np.ndarray):
        return [plain(x) for x in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj
