"""A bag recorded from the running sim node holds every message the sim published, intact,
as read by the third-party `rosbags` library and mcap-ros2-support's decoder."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest
import rclpy
from bag_util import DOMAINS, ROOT, Proc, plain, record
from conftest import worker_domain
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Imu, JointState

SIM_NODE = ROOT / "install" / "wow_orin_sim" / "lib" / "wow_orin_sim" / "sim_node"
SENSORS = {"/joint_states": JointState, "/imu/data": Imu}
ALL_TOPICS = [*SENSORS, "/clock", "/odom", "/diagnostics"]


def _stamp(raw: bytes) -> tuple[int, int]:
    return int.from_bytes(raw[4:8], "little"), int.from_bytes(raw[8:12], "little")


@pytest.mark.skipif(not SIM_NODE.exists(), reason=f"{SIM_NODE} not built (wow_orin_sim's "
                    "sim_node is missing): run scripts/setup.sh")
def test_bag_from_sim_node_matches_what_sim_published(ros_env, monkeypatch, tmp_path: Path):
    monkeypatch.setenv("ROS_DOMAIN_ID", str(worker_domain(DOMAINS["sim_node"])))  # see bag_util.DOMAINS
    ros_env = dict(os.environ)
    rec = record(["-o", str(tmp_path / "sim"), *ALL_TOPICS, "--chunk-interval", "0.5"],
                 ros_env, tmp_path)
    sim = Proc([str(SIM_NODE)], ros_env, tmp_path, "sim")
    ctx = Context()
    rclpy.init(context=ctx)
    heard: dict[str, list[bytes]] = {t: [] for t in SENSORS}
    deep_sensor_qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
    try:
        node = rclpy.create_node("bag_sim_client", context=ctx)
        for topic, cls in SENSORS.items():
            node.create_subscription(cls, topic, heard[topic].append, deep_sensor_qos, raw=True)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        for topic in ALL_TOPICS:
            rec.wait_text(f"subscribed {topic} ", timeout=40)
        deadline = time.monotonic() + 20
        while not all(heard.values()) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert all(heard.values()), f"client heard nothing:\n{sim.text()}"
        # 300 messages per sensor topic: 1.5 s at the sim's 200 Hz, longer when a loaded
        # machine slows the sim's real-time factor
        t_end = time.monotonic() + 60.0
        while min(len(v) for v in heard.values()) < 300 and time.monotonic() < t_end:
            executor.spin_once(timeout_sec=0.01)
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
        time.sleep(0.2)
        assert rec.stop(signal.SIGINT) == 0, rec.text()
        sim.stop(signal.SIGINT)
        rec.kill()
        sim.kill()

    path = tmp_path / "sim" / "sim_0.mcap"
    bag: dict[str, list[bytes]] = {t: [] for t in ALL_TOPICS}
    seqs: dict[str, list[int]] = {t: [] for t in ALL_TOPICS}
    with path.open("rb") as f:
        for _s, ch, m in make_reader(f).iter_messages(log_time_order=False):
            bag[ch.topic].append(m.data)
            seqs[ch.topic].append(m.sequence)
    assert all(bag[t] for t in ALL_TOPICS), {t: len(v) for t, v in bag.items()}
    common: dict[str, list[bytes]] = {}
    for topic, msgs in heard.items():
        # Every message the sim published while recording is in the bag: the DDS publication
        # sequence numbers (stored as the MCAP sequence) have no gap.
        s = seqs[topic]
        assert s == list(range(s[0], s[0] + len(s))), f"{topic}: gaps in publication sequence"
        # What the independent client heard is in the bag byte for byte (the client itself
        # may miss a sample on a busy machine: best effort).
        # The client subscribed before the recorder matched the sim, so compare over the
        # stretch both were listening.
        first = max(_stamp(msgs[0]), _stamp(bag[topic][0]))
        last = min(_stamp(msgs[-1]), _stamp(bag[topic][-1]))
        window = [d for d in bag[topic] if first <= _stamp(d) <= last]
        msgs = [m for m in msgs if first <= _stamp(m) <= last]
        by_stamp = {_stamp(d): d for d in window}
        missing = [m for m in msgs if _stamp(m) not in by_stamp]
        differ = [m for m in msgs if _stamp(m) in by_stamp and by_stamp[_stamp(m)] != m]
        assert not missing and not differ, (topic, len(missing), len(differ), len(msgs))
        assert len(window) >= 200
        assert len(msgs) >= 0.95 * len(window), topic
        common[topic] = msgs

    expected = {t: {_stamp(d): plain(deserialize_message(d, SENSORS[t])) for d in common[t]}
                for t in SENSORS}

    from rosbags.highlevel import AnyReader

    checked = 0
    with AnyReader([tmp_path / "sim"]) as reader:
        for conn, _t, raw in reader.messages():
            if conn.topic in SENSORS and _stamp(raw) in expected[conn.topic]:
                assert plain(reader.deserialize(raw, conn.msgtype)) == \
                    expected[conn.topic][_stamp(raw)]
                checked += 1
    assert checked == sum(len(v) for v in common.values())
    checked = 0
    with path.open("rb") as f:
        for _s, ch, m, msg in make_reader(
                f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            if ch.topic in SENSORS and _stamp(m.data) in expected[ch.topic]:
                assert plain(msg) == expected[ch.topic][_stamp(m.data)]
                checked += 1
    assert checked == sum(len(v) for v in common.values())
