"""One clock per domain: a second sim that would publish /clock beside another refuses to
start and says what to do (two namespaced sims gave 401 backward jumps in 4 s, nothing
logged), and runs with publish_clock:=false; `wow-orin-bag play --clock` does not play the
recorded /clock beside its own (236 backward jumps); `play --exclude REGEX` skips topics."""

from __future__ import annotations

import subprocess
import threading
import time
from pathlib import Path

import rclpy
from bag_util import BIN
from conftest import installed_exe
from policy_util import stop
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState


class Listener:
    """/clock (its values in order of arrival) and message counts per topic."""

    def __init__(self, topics: dict[str, type]) -> None:
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("clock_test", context=self.ctx)
        self.lock = threading.Lock()
        self.clock: list[float] = []
        self.counts = dict.fromkeys(topics, 0)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(Clock, "/clock", self._on_clock, qos)
        for name, kind in topics.items():
            self.node.create_subscription(kind, name, lambda _m, name=name: self._count(name),
                                          QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT))
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.thread = threading.Thread(target=self.ex.spin, daemon=True)
        self.thread.start()

    def _on_clock(self, m: Clock) -> None:
        with self.lock:
            self.clock.append(m.clock.sec + m.clock.nanosec * 1e-9)

    def _count(self, name: str) -> None:
        with self.lock:
            self.counts[name] += 1

    def backward_jumps(self) -> int:
        with self.lock:
            return sum(b < a for a, b in zip(self.clock, self.clock[1:], strict=False))

    def wait(self, pred, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not pred():
            assert time.monotonic() < deadline, f"timed out waiting for {what}"
            time.sleep(0.02)

    def close(self) -> None:
        self.ex.shutdown(timeout_sec=10.0)
        self.thread.join(timeout=10.0)  # spin has returned: the context may go (a loaded machine)
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


def _sim(env: dict, ns: str, *params: str) -> subprocess.Popen:
    args = [installed_exe("wow_orin_sim", "sim_node"), "--ros-args", "-r", f"__ns:={ns}",
            "-p", "real_time_factor:=0.5"]
    for p in params:
        args += ["-p", p]
    return subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_a_second_sim_clock_is_refused_and_runs_without_it(ros_env) -> None:
    listen = Listener({"/robot2/joint_states": JointState})
    first = _sim(ros_env, "/robot1")
    second = None
    try:
        listen.wait(lambda: len(listen.clock) > 10, 60, "the first sim's /clock")
        refused = _sim(ros_env, "/robot2")
        try:
            out, err = refused.communicate(timeout=60)
        finally:
            if refused.poll() is None:
                refused.kill()
                refused.wait()
        assert refused.returncode == 2, out + err
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith("sim_node: error:"), err
        assert "publish_clock:=false" in lines[0] and "already publish" in lines[0], lines[0]
        assert "/robot1/sim_node" in lines[0] or "not yet named" in lines[0], lines[0]
        second = _sim(ros_env, "/robot2", "publish_clock:=false")
        listen.wait(lambda: listen.counts["/robot2/joint_states"] > 100, 60, "the second sim's state")
        n = len(listen.clock)
        listen.wait(lambda: len(listen.clock) > n + 200, 60, "more /clock")
        assert listen.node.count_publishers("/clock") == 1
        assert listen.backward_jumps() == 0
    finally:
        listen.close()
        for p in (second, first):
            if p is not None:
                p.send_signal(2)
                p.communicate(timeout=20)


def _clock_bag(path: Path) -> Path:
    """good_bag plus a recorded /clock holding sim time (0.005 s steps) while the log times
    are the recorder's wall clock (1e9 s): what a recording of a running sim holds."""
    from rclpy.serialization import serialize_message

    from wow_orin_bag.bag_writer import BagWriter

    bag = BagWriter(path / "b", compression="none")
    bag.add_topic("/clock", "rosgraph_msgs/msg/Clock", [])
    bag.add_topic("/joint_states", "sensor_msgs/msg/JointState", [])
    bag.add_topic("/imu/data", "sensor_msgs/msg/Imu", [])
    from bag_messages import FACTORIES

    for i in range(200):
        t = 10**18 + i * 5_000_000
        c = Clock()
        c.clock.sec, c.clock.nanosec = divmod(i * 5_000_000, 1_000_000_000)
        bag.write("/clock", t, t, serialize_message(c))
        for topic, make in FACTORIES.items():
            bag.write(topic, t, t, serialize_message(make(i)))
    bag.close()
    return path / "b"


def test_play_clock_skips_the_recorded_clock_and_exclude_skips_topics(ros_env, tmp_path) -> None:
    bag = _clock_bag(tmp_path)
    listen = Listener({"/joint_states": JointState, "/imu/data": Imu})
    try:
        r = subprocess.run([str(BIN.parents[2] / "bin" / "wow-orin-bag"), "play", str(bag), "--clock", "200",
                            "--exclude", "^/imu", "--wait-for-subscribers", "1"],
                           env=ros_env, capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        assert "the recorded /clock is not played" in r.stderr, r.stderr
        listen.wait(lambda: listen.counts["/joint_states"] >= 150, 20, "the played joint states")
        time.sleep(0.3)
        assert len(listen.clock) > 50
        assert listen.backward_jumps() == 0, listen.clock[:20]
        assert min(listen.clock) >= 1e9  # the bag's time only, never the recorded sim time
        assert listen.counts["/imu/data"] == 0
    finally:
        listen.close()


def test_record_exclude_skips_topics(ros_env, tmp_path) -> None:
    """`record --all --exclude REGEX` (as ros2 bag record): the excluded topic is not in the bag.
    The replay waits until every topic has a subscriber: this test's own on the excluded one and
    on /clock, the recorder's on the rest (a fixed delay lost the race to discovery at load 7)."""
    bag = _clock_bag(tmp_path)
    out = tmp_path / "rec"
    listen = Listener({"/imu/data": Imu})
    rec = subprocess.Popen([str(BIN / "record"), "--all", "--exclude", "^/imu", "-o", str(out)], env=ros_env,
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        started = ""  # the recorder is up (its imports take seconds on a loaded machine) ...
        while "recording to" not in started and rec.poll() is None:
            started = rec.stdout.readline() if rec.stdout else ""
        # ... and discovers the replay's topics (every 0.2 s) while the replay waits for it
        r = subprocess.run([str(BIN / "replay"), str(bag), "--wait-for-subscribers", "1", "--delay", "0.5"],
                           env=ros_env, capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        time.sleep(1.0)
    finally:
        log = stop(rec)
        listen.close()
    info = subprocess.run([str(BIN / "info"), str(out)], capture_output=True, text=True, timeout=60)
    assert "/joint_states" in info.stdout and "/imu/data" not in info.stdout, info.stdout + log
