"""Bag files without a running graph: schemas, writer crash-safety, other tools' bags, bad
inputs, launch files and parameter YAMLs of wow_orin_bringup."""

from __future__ import annotations

import ast
import re
import sqlite3
import subprocess
from pathlib import Path

import pytest
import yaml
from bag_messages import FACTORIES, imu, joint_state
from bag_util import ROOT, cli
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.writer import Writer
from rclpy.serialization import serialize_message

from wow_orin_bag.bag_reader import Bag
from wow_orin_bag.bag_writer import BagWriter
from wow_orin_bag.msgdefs import SEPARATOR, message_definition
from wow_orin_bag.rosargs import split_ros_args

PKG = ROOT / "src" / "wow_orin_bringup"
TYPES = ["sensor_msgs/msg/JointState", "sensor_msgs/msg/Imu", "nav_msgs/msg/Odometry",
         "diagnostic_msgs/msg/DiagnosticArray", "rosgraph_msgs/msg/Clock"]


@pytest.mark.parametrize("type_name", TYPES)
def test_schema_has_every_dependency_and_parses(type_name):
    """Both third-party parsers build the type from our text alone, with the same fields."""
    from mcap_ros2._dynamic import generate_dynamic
    from rosbags.typesys import Stores, get_typestore
    from rosbags.typesys.msg import get_types_from_msg

    text = message_definition(type_name)
    want, _ = get_typestore(Stores.ROS2_JAZZY).generate_msgdef(type_name, ros_version=2)
    deps = set(re.findall(r"^MSG: (\S+)$", text, re.M))
    assert deps == set(re.findall(r"^MSG: (\S+)$", want, re.M))
    types = {}
    for i, part in enumerate(text.split(SEPARATOR + "\n")):
        name = type_name if i == 0 else part.splitlines()[0][len("MSG: "):]
        body = part if i == 0 else part.split("\n", 1)[1]
        types.update(get_types_from_msg(body, name))
    assert type_name in types
    assert type_name in generate_dynamic(type_name, text)


def _write(bag: BagWriter, n: int) -> None:
    for i in range(n):
        for topic, make in FACTORIES.items():
            bag.write(topic, 10**18 + i * 5_000_000, 10**18 + i * 5_000_000 - 1000,
                      serialize_message(make(i)))


def _add_topics(bag: BagWriter) -> None:
    bag.add_topic("/joint_states", "sensor_msgs/msg/JointState", [])
    bag.add_topic("/imu/data", "sensor_msgs/msg/Imu", [])


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_writer_metadata_tracks_completed_chunks(tmp_path, compression):
    """Before close, metadata.yaml counts exactly what a streaming reader gets from disk."""
    bag = BagWriter(tmp_path / "b", compression=compression, chunk_bytes=20_000)
    _add_topics(bag)
    _write(bag, 100)  # ~73 kB: several completed chunks, one open
    meta = yaml.safe_load((tmp_path / "b" / "metadata.yaml").read_text())
    on_disk = meta["rosbag2_bagfile_information"]["message_count"]
    with (tmp_path / "b" / "b_0.mcap").open("rb") as f:
        n = 0
        try:
            for rec in StreamReader(f).records:
                n += type(rec).__name__ == "Message"
        except Exception:  # noqa: BLE001 - no footer yet
            pass
    assert 0 < on_disk < 200 and n == on_disk
    bag.close()
    with (tmp_path / "b" / "b_0.mcap").open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary.statistics.message_count == 200
    expected = "" if compression == "none" else compression
    assert {c.compression for c in summary.chunk_indexes} == {expected}
    info = Bag(tmp_path / "b").info()
    assert info.count == 200 and info.topics["/imu/data"].count == 100
    assert info.duration_ns == 99 * 5_000_000


@pytest.mark.parametrize("storage", ["MCAP", "SQLITE3"])
def test_reads_bags_written_by_rosbags(tmp_path, storage):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    path = tmp_path / "theirs"
    sent: dict[str, list[bytes]] = {t: [] for t in FACTORIES}
    with Writer(path, version=9, storage_plugin=getattr(StoragePlugin, storage)) as w:
        conns = {t: w.add_connection(t, type(f(0)).__module__.split(".")[0] + "/msg/"
                                     + type(f(0)).__name__, typestore=ts)
                 for t, f in FACTORIES.items()}
        for i in range(20):
            for topic, make in FACTORIES.items():
                data = serialize_message(make(i))
                sent[topic].append(data)
                w.write(conns[topic], 1_700_000_000 * 10**9 + i * 10_000_000, data)
    r = cli("info", str(path))
    assert r.returncode == 0, r.stderr
    assert f"Storage id:        {storage.lower()}" in r.stdout
    assert "Topic: /imu/data | Type: sensor_msgs/msg/Imu | Count: 20 |" in r.stdout
    assert "Duration:          0.190000000s" in r.stdout
    got: dict[str, list[bytes]] = {t: [] for t in FACTORIES}
    for m in Bag(path).messages():
        got[m.topic].append(m.data)
    assert got == sent
    r = cli("replay", str(path), "--rate", "4")
    assert r.returncode == 0, r.stderr
    assert "Replayed 40 messages" in r.stdout


def _good_bag(tmp_path: Path) -> Path:
    bag = BagWriter(tmp_path / "good", chunk_bytes=10_000)
    _add_topics(bag)
    _write(bag, 60)
    bag.close()
    return tmp_path / "good"


def _bad_inputs(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    """name -> (path, words the error must contain)."""
    good = _good_bag(tmp_path)
    data = (good / "good_0.mcap").read_bytes()
    cases: dict[str, tuple[Path, str]] = {}
    cases["missing"] = (tmp_path / "nope", "does not exist")
    (tmp_path / "empty").mkdir()
    cases["empty_dir"] = (tmp_path / "empty", "not a bag")
    (tmp_path / "random.mcap").write_bytes(bytes(range(256)) * 20)
    cases["random_bytes"] = (tmp_path / "random.mcap", "neither an MCAP nor an SQLite3")
    (tmp_path / "notes.txt").write_text("hello\n")
    cases["text_file"] = (tmp_path / "notes.txt", "neither an MCAP nor an SQLite3")
    (tmp_path / "half.mcap").write_bytes(data[: len(data) // 2])
    cases["truncated_half"] = (tmp_path / "half.mcap", "truncated")
    (tmp_path / "head.mcap").write_bytes(data[:12])
    cases["truncated_header"] = (tmp_path / "head.mcap", "truncated")
    with (tmp_path / "json.mcap").open("wb") as f:
        w = Writer(f)
        w.start(profile="", library="test")
        sid = w.register_schema("Point", "jsonschema", b"{}")
        cid = w.register_channel("/points", "json", sid)
        w.add_message(cid, 1, b'{"x": 1}', 1)
        w.finish()
    cases["non_ros_mcap"] = (tmp_path / "json.mcap", "not a ROS 2 bag")
    (tmp_path / "badmeta").mkdir()
    (tmp_path / "badmeta" / "metadata.yaml").write_text("rosbag2_bagfile_information: [: {\n")
    cases["bad_metadata"] = (tmp_path / "badmeta", "not a rosbag2 metadata file")
    (tmp_path / "lost").mkdir()
    (tmp_path / "lost" / "metadata.yaml").write_text(yaml.safe_dump(
        {"rosbag2_bagfile_information": {"relative_file_paths": ["lost_0.mcap"]}}))
    cases["metadata_missing_file"] = (tmp_path / "lost", "missing files")
    db = sqlite3.connect(tmp_path / "other.db3")
    db.execute("CREATE TABLE t (x)")
    db.commit()
    db.close()
    cases["foreign_sqlite"] = (tmp_path / "other.db3", "not a readable rosbag2 SQLite3 bag")
    return cases


def test_bad_inputs_give_clear_errors(tmp_path):
    cases = _bad_inputs(tmp_path)
    for name, (path, words) in cases.items():
        r = cli("info", str(path))
        assert r.returncode == 2, (name, r.stdout, r.stderr)
        assert r.stderr.startswith("info: error: ") and words in r.stderr, (name, r.stderr)
        assert "Traceback" not in r.stderr, name
    for name in ("missing", "truncated_half", "non_ros_mcap"):
        r = cli("replay", str(cases[name][0]))
        assert r.returncode == 2 and cases[name][1] in r.stderr, (name, r.stderr)
        assert "Traceback" not in r.stderr


def test_corrupt_chunk_fails_replay_cleanly(tmp_path):
    good = _good_bag(tmp_path)
    path = good / "good_0.mcap"
    data = bytearray(path.read_bytes())
    with path.open("rb") as f:
        first = make_reader(f).get_summary().chunk_indexes[0]
    mid = first.chunk_start_offset + first.chunk_length // 2
    data[mid:mid + 16] = bytes(16)
    path.write_bytes(bytes(data))
    r = cli("replay", str(good), "--rate", "100")
    assert r.returncode == 2 and "replay: error:" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr


def test_recover_reads_completed_chunks_of_truncated_file(tmp_path):
    good = _good_bag(tmp_path)
    data = (good / "good_0.mcap").read_bytes()
    with (good / "good_0.mcap").open("rb") as f:
        last = make_reader(f).get_summary().chunk_indexes[-1]
    (tmp_path / "cut.mcap").write_bytes(data[: last.chunk_start_offset + last.chunk_length - 5])
    msgs = list(Bag(tmp_path / "cut.mcap", recover=True).messages())
    assert 0 < len(msgs) < 120
    want = [serialize_message(FACTORIES[m.topic](i // 2)) for i, m in enumerate(msgs)]
    assert [m.data for m in msgs] == want
    assert [m.log_time for m in msgs] == sorted(m.log_time for m in msgs)


def test_split_ros_args_keeps_remaps():
    ours, ros = split_ros_args(["replay", "bag", "--remap", "/a:=/b", "--ros-args", "-r",
                                "__node:=p", "--", "--rate", "2"])
    assert ours == ["bag", "--remap", "/a:=/b", "--rate", "2"]
    assert ros == ["replay", "--ros-args", "-r", "__node:=p"]


def _console_scripts(pkg: str) -> set[str]:
    tree = ast.parse((ROOT / "src" / pkg / "setup.py").read_text())
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and "=" in node.value \
                and ":" in node.value:
            names.add(node.value.split("=")[0].strip())
    return names


def _launch_nodes(path: Path) -> list[tuple[str, str]]:
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Call) and getattr(node.func, "id", "") == "Node":
            kw = {k.arg: k.value.value for k in node.keywords
                  if isinstance(k.value, ast.Constant)}
            out.append((kw["package"], kw["executable"]))
    return out


@pytest.mark.parametrize("launch_file,expected", [
    ("sim.launch.py", {"wow_orin_sim", "wow_orin_policy", "wow_orin_bag"}),
    ("robot.launch.py", {"wow_orin_hw", "wow_orin_policy", "wow_orin_bag"}),
])
def test_launch_files_reference_real_executables(launch_file, expected):
    path = PKG / "launch" / launch_file
    nodes = _launch_nodes(path)
    assert {p for p, _ in nodes} == expected
    tree = ast.parse(path.read_text())
    assert any(isinstance(n, ast.FunctionDef) and n.name == "generate_launch_description"
               for n in tree.body)
    for pkg, exe in nodes:
        assert (ROOT / "src" / pkg / "package.xml").is_file(), pkg
        if exe not in _console_scripts(pkg):
            if pkg == "wow_orin_policy":  # being written in another issue
                pytest.xfail(f"{pkg} does not declare the {exe} entry point yet")
            pytest.fail(f"{launch_file}: {pkg} has no console script {exe}")
    for ref in re.findall(r'"([a-z]+\.yaml)"', path.read_text()):
        assert (PKG / "config" / ref).is_file()


def _published(pkg: str, exe: str) -> set[str]:
    src = ROOT / "src" / pkg / pkg / f"{exe}.py"
    text = src.read_text() if src.is_file() else ""
    return {t.lstrip("/") for t in re.findall(r'create_publisher\(\s*\w+,\s*"([^"]+)"', text)}


def test_robot_launch_publishes_every_topic_its_nodes_wait_for():
    """On the hardware path nothing waits on a topic nobody publishes: the topics the
    policy's stale check waits for, hw_node's commands and what the recorder records (less
    the operator's /cmd_vel) all have a publisher among the launch file's nodes."""
    path = PKG / "launch" / "robot.launch.py"
    published = set().union(*(_published(p, e) for p, e in _launch_nodes(path)))
    policy = (ROOT / "src/wow_orin_policy/wow_orin_policy/policy_node.py").read_text()
    waited = set(re.findall(r'\("/([\w/]+)", self\.rx_\w+\)', policy))
    assert waited == {"joint_states", "imu/data"}, waited  # the check this test reads changed
    recorded = {a.value.lstrip("/") for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, ast.Constant)
                for a in [n] if isinstance(a.value, str) and a.value.startswith("/")}
    missing = (waited | {"joint_commands"} | recorded) - {"cmd_vel"} - published
    assert not missing, f"no node of robot.launch.py publishes {sorted(missing)}"


def test_parameter_yamls_match_sim_node():
    sim = yaml.safe_load((PKG / "config" / "sim.yaml").read_text())["sim_node"]["ros__parameters"]
    assert "physics_dt" not in sim and "control_dt" not in sim  # robot.yaml's timing is the one source
    from wow_orin_hw.params import PARAMETERS as HW
    from wow_orin_policy.node_parameters import PARAMETERS as POLICY
    from wow_orin_sim.node_parameters import PARAMETERS as SIM

    declared = {p.name for p in SIM}  # the node's one declaration
    assert set(sim) <= declared, set(sim) - declared
    policy = yaml.safe_load((PKG / "config" / "policy.yaml").read_text())["policy_node"]["ros__parameters"]
    assert set(policy) == {"bundle"} and set(policy) <= {p.name for p in POLICY}
    hw = yaml.safe_load((PKG / "config" / "hw.yaml").read_text())["hw_node"]["ros__parameters"]
    assert "bus_config" in hw
    assert set(hw) <= {p.name for p in HW}  # hw_node refuses an undeclared override
    imu = yaml.safe_load((PKG / "config" / "hw.yaml").read_text())["imu_node"]["ros__parameters"]
    from wow_orin_hw.imu_params import IMU_PARAMETERS

    assert "port" in imu and set(imu) <= {p.name for p in IMU_PARAMETERS}, set(imu)  # refused otherwise


def test_message_factories_are_distinct():
    """Guard for the e2e tests: message i differs from message j."""
    assert serialize_message(joint_state(1)) != serialize_message(joint_state(2))
    assert serialize_message(imu(1)) != serialize_message(imu(2))


@pytest.mark.parametrize("command", ["record", "play", "info"])
def test_wow_orin_bag_dispatches_to_each_tool(command):
    exe = ROOT / "install" / "bin" / "wow-orin-bag"
    r = subprocess.run([str(exe), command, "--help"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.startswith("usage:") and "Traceback" not in r.stderr, r.stderr


def test_wow_orin_bag_refuses_an_unknown_command():
    exe = ROOT / "install" / "bin" / "wow-orin-bag"
    r = subprocess.run([str(exe), "rm", "-rf"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "unknown command" in r.stderr
