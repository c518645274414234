"""Recorder/replay end to end: real installed executables in subprocesses, DDS on localhost."""

from __future__ import annotations

import signal
import statistics
import struct
import time
from pathlib import Path

import pytest
import yaml
from bag_messages import FACTORIES
from bag_util import cli, isolated_env, plain, publisher, record
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import deserialize_message

N = 300  # messages per topic at 200 Hz: 1.5 s
# Replay keeps each message's place to within half a publishing period (2.5 ms): a replay that
# ignored the recorded times would be hundreds of ms off, and scheduling on a loaded machine
# moves messages by a millisecond or two.
TIMING_TOLERANCE_MS = 0.5 * 1000.0 / 200.0
TOPICS = ["/joint_states", "/imu/data"]


def _stamp_index(raw: bytes) -> int:
    """Message index i from the CDR header stamp (sec == i, see bag_messages)."""
    return int.from_bytes(raw[4:8], "little")


def read_raw(mcap_path: Path) -> dict[str, list[tuple[int, bytes]]]:
    out: dict[str, list[tuple[int, bytes]]] = {}
    with mcap_path.open("rb") as f:
        for _s, ch, m in make_reader(f).iter_messages(log_time_order=True):
            out.setdefault(ch.topic, []).append((m.log_time, m.data))
    return out


@pytest.fixture(scope="module")
def published_bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, str]]:
    """Bag of N JointState + N Imu from the test publisher, stopped with SIGINT."""
    tmp = tmp_path_factory.mktemp("published")
    env = isolated_env("published_bag")
    rec = record(["-o", str(tmp / "run1"), *TOPICS, "--chunk-interval", "0.5"], env, tmp)
    try:
        pub = publisher(["--count", str(N), "--rate", "200"], env, tmp)
        assert pub.wait(40) == 0, pub.text()
        time.sleep(0.3)
        assert rec.stop(signal.SIGINT) == 0, rec.text()
    finally:
        rec.kill()
    assert f"{2 * N} messages on 2 topics" in rec.text(), rec.text()
    assert "0 dropped" in rec.text()
    return tmp / "run1", env


def test_sigint_gives_complete_rosbag2_layout(published_bag):
    bag, _ = published_bag
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "run1_0.mcap"]
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == ["run1_0.mcap"]
    assert meta["message_count"] == 2 * N
    assert meta["duration"]["nanoseconds"] > 1.2e9
    assert meta["starting_time"]["nanoseconds_since_epoch"] > 0
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in meta["topics_with_message_count"]}
    assert counts == {"/joint_states": N, "/imu/data": N}
    for t in meta["topics_with_message_count"]:
        qos = t["topic_metadata"]["offered_qos_profiles"]
        assert qos and qos[0]["reliability"] == "reliable"
        assert t["topic_metadata"]["type_description_hash"].startswith("RIHS01_")

    with (bag / "run1_0.mcap").open("rb") as f:
        reader = make_reader(f)
        header, summary = reader.get_header(), reader.get_summary()
        assert header.profile == "ros2"
        assert summary.statistics.message_count == 2 * N
        schemas = {s.name: s for s in summary.schemas.values()}
        assert set(schemas) == {"sensor_msgs/msg/JointState", "sensor_msgs/msg/Imu"}
        assert all(s.encoding == "ros2msg" for s in schemas.values())
        js = schemas["sensor_msgs/msg/JointState"].data.decode()
        assert "MSG: std_msgs/Header" in js and "MSG: builtin_interfaces/Time" in js
        assert "MSG: geometry_msgs/Quaternion" in schemas["sensor_msgs/msg/Imu"].data.decode()
        assert all(c.message_encoding == "cdr" and "offered_qos_profiles" in c.metadata
                   for c in summary.channels.values())
        assert len(summary.chunk_indexes) >= 2  # chunked (0.5 s chunks over 1.5 s)
        assert all(ci.compression == "zstd" and ci.message_index_offsets
                   for ci in summary.chunk_indexes)
        for _s, _c, m in reader.iter_messages():
            assert m.publish_time > 0 and m.log_time >= m.publish_time - 10**6

    info = cli("info", str(bag))
    assert info.returncode == 0, info.stderr
    assert "Storage id:        mcap" in info.stdout
    assert f"Messages:          {2 * N}" in info.stdout
    assert (f"Topic: /joint_states | Type: sensor_msgs/msg/JointState | Count: {N} | "
            "Serialization Format: cdr") in info.stdout


def test_rosbags_and_mcap_ros2_read_every_message_intact(published_bag):
    """Third-party readers decode with the bag's own schemas; contents equal what was sent."""
    from rosbags.highlevel import AnyReader

    bag, _ = published_bag
    got: dict[str, list] = {t: [] for t in TOPICS}
    with AnyReader([bag]) as reader:  # no default typestore: types come from the schemas
        for conn, _t, raw in reader.messages():
            got[conn.topic].append(plain(reader.deserialize(raw, conn.msgtype)))
    for topic, make in FACTORIES.items():
        assert got[topic] == [plain(make(i)) for i in range(N)], topic

    decoded: dict[str, list] = {t: [] for t in TOPICS}
    with (bag / "run1_0.mcap").open("rb") as f:
        for _s, ch, _m, msg in make_reader(
                f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            decoded[ch.topic].append(plain(msg))
    for topic, make in FACTORIES.items():
        assert decoded[topic] == [plain(make(i)) for i in range(N)], topic

    # rclpy's own deserializer on the stored CDR (padding bytes are not deterministic, so
    # compare values rather than bytes with a fresh serialization).
    raw = read_raw(bag / "run1_0.mcap")
    for topic, make in FACTORIES.items():
        cls = type(make(0))
        assert [plain(deserialize_message(d, cls)) for _t, d in raw[topic]] == \
            [plain(make(i)) for i in range(N)]


def test_record_replay_record_same_messages_and_timing(published_bag, tmp_path):
    bag1, _ = published_bag
    env = isolated_env("record_replay_record")
    rec = record(["-o", str(tmp_path / "run2"), *TOPICS], env, tmp_path, "record2")
    try:
        play = cli("replay", str(bag1), "--wait-for-subscribers", "1", "--delay", "0.3",
                   env=env)
        assert play.returncode == 0, play.stderr
        assert f"Replayed {2 * N} messages" in play.stdout
        time.sleep(0.3)
        assert rec.stop(signal.SIGTERM) == 0, rec.text()  # SIGTERM closes cleanly too
    finally:
        rec.kill()
    first, second = read_raw(bag1 / "run1_0.mcap"), read_raw(tmp_path / "run2" / "run2_0.mcap")
    for topic in TOPICS:
        assert [d for _t, d in second[topic]] == [d for _t, d in first[topic]], topic
    # Relative timing: each message's time in run2 minus its time in run1, less the constant
    # shift (replay start + delivery latency), i.e. how far it moved relative to the others.
    t2 = {(topic, _stamp_index(d)): t for topic in TOPICS for t, d in second[topic]}
    shifts = [t2[(topic, _stamp_index(d))] - t for topic in TOPICS for t, d in first[topic]]
    shift = statistics.median(shifts)
    errors = [abs(x - shift) / 1e6 for x in shifts]
    assert statistics.median(errors) <= TIMING_TOLERANCE_MS, f"median timing error {statistics.median(errors)} ms"
    ordered = sorted(first[TOPICS[0]])  # consecutive intervals of one topic, too
    got = [t2[(TOPICS[0], _stamp_index(d))] for _t, d in ordered]
    interval_err = [abs((got[k + 1] - got[k]) - (ordered[k + 1][0] - ordered[k][0])) / 1e6
                    for k in range(len(got) - 1)]
    assert statistics.median(interval_err) <= TIMING_TOLERANCE_MS


def test_replay_selection_remap_rate_window_and_clock(published_bag, tmp_path):
    bag1, _ = published_bag
    env = isolated_env("replay_options")
    rec = record(["-o", str(tmp_path / "sel"), "/imu_replayed", "/clock", "/joint_states"],
                 env, tmp_path, "record3")
    try:
        play = cli("replay", str(bag1), "--topics", "/imu/data", "--remap",
                   "/imu/data:=/imu_replayed", "--rate", "2", "--start", "0.5", "--duration",
                   "0.5", "--clock", "100", "--wait-for-subscribers", "1", "--delay", "0.5",
                   env=env)
        assert play.returncode == 0, play.stderr
        time.sleep(0.3)
        assert rec.stop() == 0, rec.text()
    finally:
        rec.kill()
    src = read_raw(bag1 / "run1_0.mcap")["/imu/data"]
    t0 = min(t for topic in TOPICS for t, _d in read_raw(bag1 / "run1_0.mcap")[topic])
    window = [(t, d) for t, d in src if t0 + 0.5e9 <= t < t0 + 1.0e9]
    out = read_raw(tmp_path / "sel" / "sel_0.mcap")
    assert "/joint_states" not in out  # not selected
    assert [d for _t, d in out["/imu_replayed"]] == [d for _t, d in window]
    # --rate 2: intervals halve (median over intervals: robust to a late wake-up on a busy box)
    src_iv = [b[0] - a[0] for a, b in zip(window, window[1:], strict=False)]
    got = out["/imu_replayed"]
    out_iv = [b[0] - a[0] for a, b in zip(got, got[1:], strict=False)]
    assert statistics.median(out_iv) == pytest.approx(statistics.median(src_iv) / 2, abs=1e6)
    assert sum(out_iv) == pytest.approx(sum(src_iv) / 2, rel=0.2)
    clocks = [int.from_bytes(d[4:8], "little") * 10**9 + int.from_bytes(d[8:12], "little")
              for _t, d in out["/clock"]]
    assert len(clocks) >= 15 and clocks == sorted(clocks)  # ~25 ticks over 0.25 s wall
    assert t0 + 0.45e9 <= clocks[0] and clocks[-1] <= t0 + 1.05e9  # bag time of the window


def test_sigkill_leaves_completed_chunks_readable(tmp_path):
    """--all picks up topics that appear after the recorder; SIGKILL mid-stream loses at most
    the open chunk: everything before is readable with mcap's streaming (non-indexed) reader."""
    env = isolated_env("sigkill")
    rec = record(["-o", str(tmp_path / "killed"), "--all", "--chunk-interval", "0.25"],
                 env, tmp_path)
    try:
        rec.wait_text("recording to")
        time.sleep(0.5)  # the publisher appears after the recorder started
        pub = publisher(["--count", "600", "--rate", "200", "--qos", "sensor"], env, tmp_path)
        rec.wait_text("subscribed /imu/data")
        rec.wait_text("subscribed /joint_states")
        time.sleep(2.0)  # ~1.5 s of publishing
        rec.p.send_signal(signal.SIGKILL)
        rec.wait()
        pub.wait(30)
    finally:
        rec.kill()
    path = tmp_path / "killed" / "killed_0.mcap"
    recovered: dict[str, list[bytes]] = {t: [] for t in TOPICS}
    decoded: list[tuple[str, object]] = []
    with path.open("rb") as f:
        reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
        try:  # file order, no sorting: it stops at the truncated tail
            for _s, ch, m, msg in reader.iter_decoded_messages(log_time_order=False):
                if ch.topic in recovered:
                    recovered[ch.topic].append(m.data)
                    decoded.append((ch.topic, msg))
        except (McapError, struct.error):
            pass  # the partial record a SIGKILL leaves at the end
    for topic, msg in decoded:
        assert plain(msg) == plain(FACTORIES[topic](msg.header.stamp.sec))
    for topic, msgs in recovered.items():
        idx = [_stamp_index(d) for d in msgs]
        assert len(idx) >= 150, f"{topic}: only {len(idx)} messages recovered"
        assert idx == list(range(len(idx))), f"{topic}: gaps in recovered messages"
        cls = type(FACTORIES[topic](0))
        assert [plain(deserialize_message(d, cls)) for d in msgs] == \
            [plain(FACTORIES[topic](i)) for i in idx]
    # metadata.yaml is rewritten after each chunk reaches the disk, so a SIGKILL between the
    # two leaves it at most one chunk (0.25 s at 200 Hz, ~50 messages) behind, never ahead.
    meta = yaml.safe_load((tmp_path / "killed" / "metadata.yaml").read_text())
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in meta["rosbag2_bagfile_information"]["topics_with_message_count"]}
    for t in TOPICS:
        assert 0 <= len(recovered[t]) - counts[t] <= 100, (t, counts[t], len(recovered[t]))
    # Our tools refuse the truncated file clearly, and read it with --recover.
    r = cli("info", str(tmp_path / "killed"))
    assert r.returncode == 2 and "truncated" in r.stderr and "--recover" in r.stderr
    assert "Traceback" not in r.stderr
    r = cli("info", "--recover", str(tmp_path / "killed"))
    assert r.returncode == 0, r.stderr
    assert f"Count: {len(recovered['/imu/data'])} |" in r.stdout
