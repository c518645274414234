"""Hostile and broken bags and arguments: each gives one line naming what is wrong and exit
code 2, never a traceback, a hang, an unbounded allocation, a file outside the bag or an
import of anything but a ROS message package; a failed metadata write leaves no .tmp file."""

from __future__ import annotations

import random
import sqlite3
import struct
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from bag_util import BIN, cli, good_bag
from mcap.reader import make_reader
from mcap.writer import Writer

from wow_orin_bag.bag_reader import Bag, BagError
from wow_orin_bag.msgdefs import MsgDefError, import_message_class

ZEN = "Beautiful is better than ugly"  # what `import this` prints


def _one_line_error(r: subprocess.CompletedProcess[str], tool: str, words: str, case: str = "") -> None:
    err = r.stderr.strip().splitlines()
    assert r.returncode == 2, (case, r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr + r.stdout, (case, r.stderr)
    errors = [ln for ln in err if ln.startswith(f"{tool}: error: ")]
    assert len(errors) == 1 and words in errors[0], (case, r.stderr)
    assert len(errors[0]) < 600, (case, errors[0])


def _meta(tmp: Path, name: str, info: object, raw: str | bytes | None = None) -> Path:
    """A copy of a good bag whose metadata.yaml is replaced."""
    bag = good_bag(tmp / name)
    text = raw if raw is not None else yaml.safe_dump({"rosbag2_bagfile_information": info})
    (bag / "metadata.yaml").write_bytes(text if isinstance(text, bytes) else text.encode())
    return bag


def _alias_bomb() -> str:
    lines = ['a: &a ["x","x","x","x","x","x","x","x","x"]']
    for i in range(1, 10):
        prev, cur = chr(96 + i), chr(97 + i)
        lines.append(f"{cur}: &{cur} [" + ",".join([f"*{prev}"] * 9) + "]")
    return "\n".join(lines) + "\nrosbag2_bagfile_information: {ros_distro: *j}\n"


def metadata_cases(tmp: Path) -> dict[str, tuple[Path, str]]:
    """name -> (bag, words the one error line must contain)."""
    ok = {"relative_file_paths": ["m_0.mcap"]}
    outside = good_bag(tmp / "outside_bag") / "outside_bag_0.mcap"
    cases = {
        "info_is_a_list": (_meta(tmp, "m1", [1, 2]), "not a rosbag2 metadata file"),
        "document_is_text": (_meta(tmp, "m2", None, raw="hello\n"), "not a rosbag2 metadata file"),
        "paths_is_a_string": (_meta(tmp, "m3", {"relative_file_paths": "m3_0.mcap"}),
                              "relative_file_paths must be a list of str"),
        "paths_are_ints": (_meta(tmp, "m4", {"relative_file_paths": [1, 2]}),
                           "relative_file_paths must be a list of str"),
        "compression_is_a_list": (_meta(tmp, "m5", {**ok, "compression_mode": ["x"]}),
                                  "compression_mode must be a str"),
        "topics_is_a_mapping": (_meta(tmp, "m6", {"topics_with_message_count": {"a": 1}}),
                                "topics_with_message_count must be a list of dict"),
        "topic_name_is_a_list": (_meta(tmp, "m7", {"topics_with_message_count": [
            {"topic_metadata": {"name": [1]}}]}), "needs a topic_metadata mapping with a name"),
        "distro_is_a_mapping": (_meta(tmp, "m8", {"ros_distro": {"a": 1}}),
                                "ros_distro must be a str"),
        "alias_bomb": (_meta(tmp, "m9", None, raw=_alias_bomb()), "ros_distro must be a str"),
        "deep_nesting": (_meta(tmp, "m10", None, raw="a: " + "[" * 100_000),
                         "not a rosbag2 metadata file"),
        "not_utf8": (_meta(tmp, "m11", None, raw=b"\xff\xfe\x00bad"), "not a rosbag2 metadata file"),
        "huge": (_meta(tmp, "m12", None, raw=b"#" * (17 << 20)), "larger than 16 MiB"),
        "path_to_parent": (_meta(tmp, "m13", {"relative_file_paths": [
            "../outside_bag/outside_bag_0.mcap"]}), "lies outside the bag directory"),
        "absolute_path": (_meta(tmp, "m14", {"relative_file_paths": [str(outside)]}),
                          "must be relative file names"),
        "null_byte": (_meta(tmp, "m15", {"relative_file_paths": ["m15\x00_0.mcap"]}),
                      "must be relative file names"),
        "empty_name": (_meta(tmp, "m16", {"relative_file_paths": [""]}),
                       "must be relative file names"),
        "unsupported_compression": (_meta(tmp, "m17", {**ok, "compression_mode": "FILE"}),
                                    "is not supported"),
        "same_file_100k_times": (_meta(tmp, "m19", {"relative_file_paths": ["m19_0.mcap"] * 100_000}),
                                 "at most 10000 distinct files"),
    }
    link = good_bag(tmp / "m18")
    (link / "m18_0.mcap").unlink()
    (link / "m18_0.mcap").symlink_to(outside)
    cases["symlink_outside"] = (link, "lies outside the bag directory")
    return cases


def _chunk_data_offset(path: Path, k: int = 0) -> tuple[int, int, str]:
    """(offset of chunk k's record, offset of its compressed data, compression)."""
    with path.open("rb") as f:
        ci = make_reader(f).get_summary().chunk_indexes[k]
    data = path.read_bytes()
    off = ci.chunk_start_offset
    (clen,) = struct.unpack_from("<I", data, off + 1 + 8 + 28)
    compression = data[off + 41:off + 41 + clen].decode()
    return off, off + 41 + clen + 8, compression


def _patched(src: Path, dst: Path, patch) -> Path:
    data = bytearray(src.read_bytes())
    patch(data)
    dst.write_bytes(bytes(data))
    return dst


def _zstd_fcs_offset(data: bytearray, at: int) -> tuple[int, int]:
    """(offset, size) of the frame content size field of the zstd frame at `at`."""
    assert data[at:at + 4] == b"\x28\xb5\x2f\xfd"
    fhd = data[at + 4]
    single = fhd >> 5 & 1
    size = [1 if single else 0, 2, 4, 8][fhd >> 6]
    return at + 5 + (0 if single else 1) + [0, 1, 2, 4][fhd & 3], size


def chunk_cases(tmp: Path) -> dict[str, tuple[Path, str]]:
    """Bags whose summary reads but whose chunks must not be decompressed or trusted."""
    big = good_bag(tmp / "big", n=200, chunk_bytes=1 << 20)  # one chunk of ~150 kB
    src = big / "big_0.mcap"
    off, data_at, compression = _chunk_data_offset(src)
    assert compression == "zstd"
    cases: dict[str, tuple[Path, str]] = {}

    def fcs_bomb(d: bytearray) -> None:
        at, size = _zstd_fcs_offset(d, data_at)
        assert size == 4
        d[at:at + 4] = b"\xff\xff\xff\xff"  # claims 4 GiB: zstandard would allocate it whole

    cases["zstd_frame_claims_4GiB"] = (_patched(src, tmp / "bomb.mcap", fcs_bomb), "decompresses to")

    def size_field(d: bytearray) -> None:
        d[off + 25:off + 33] = struct.pack("<Q", 1 << 40)

    cases["chunk_claims_1TiB"] = (_patched(src, tmp / "usize.mcap", size_field), "larger than 256 MiB")

    def not_zstd(d: bytearray) -> None:
        d[data_at:data_at + 4] = b"ABCD"

    cases["zstd_magic_broken"] = (_patched(src, tmp / "magic.mcap", not_zstd), "is corrupt")

    def garbage(d: bytearray) -> None:
        mid = data_at + 200
        d[mid:mid + 64] = bytes(range(64))

    cases["zstd_payload_garbage"] = (_patched(src, tmp / "garbage.mcap", garbage), "is corrupt")

    def bad_compression(d: bytearray) -> None:
        d[off + 41:off + 45] = b"lzma"

    cases["unknown_compression"] = (_patched(src, tmp / "lzma.mcap", bad_compression),
                                    "unsupported compression")
    lz = good_bag(tmp / "lz", compression="lz4") / "lz_0.mcap"
    _off, lz_at, compression = _chunk_data_offset(lz)
    assert compression == "lz4"

    def lz4_garbage(d: bytearray) -> None:
        d[lz_at + 40:lz_at + 140] = bytes(100)

    cases["lz4_payload_garbage"] = (_patched(lz, tmp / "lz4bad.mcap", lz4_garbage), "is corrupt")
    return cases


def file_cases(tmp: Path) -> dict[str, tuple[Path, str]]:
    """Files that are broken as a whole: truncated or garbled MCAP, foreign databases."""
    src = good_bag(tmp / "g") / "g_0.mcap"
    data = src.read_bytes()
    cases: dict[str, tuple[Path, str]] = {}
    for name, cut in (("magic_only", 8), ("mid_file", len(data) // 3), ("one_byte_short", len(data) - 1)):
        (tmp / f"{name}.mcap").write_bytes(data[:cut])
        cases[f"truncated_{name}"] = (tmp / f"{name}.mcap", "truncated")
    (tmp / "noise.mcap").write_bytes(data[:8] + random.Random(0).randbytes(4000) + data[:8])
    cases["noise_between_magics"] = (tmp / "noise.mcap", "is corrupt")
    with (tmp / "summary_cut.mcap").open("wb") as f:  # footer kept, summary gone
        f.write(data[: len(data) - 200] + data[-(29 + 8):])  # footer record + magic
    cases["summary_garbled"] = (tmp / "summary_cut.mcap", "is corrupt")
    return cases


def sqlite_cases(tmp: Path) -> dict[str, tuple[Path, str]]:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)

    def db3(name: str, sql: str) -> Path:
        path = tmp / name
        with Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
            c = w.add_connection("/chatter", "std_msgs/msg/String", typestore=ts)
            for i in range(5):
                w.write(c, 10**18 + i, b"\x00\x01\x00\x00\x02\x00\x00\x00x\x00")
        f = next(path.glob("*.db3"))
        db = sqlite3.connect(f)
        db.executescript(sql)
        db.commit()
        db.close()
        return f

    return {
        "text_timestamp": (db3("t1", "UPDATE messages SET timestamp = 'soon' WHERE id = 2;"),
                           "not an integer"),
        "text_payload": (db3("t2", "UPDATE messages SET data = 'hello' WHERE id = 3;"),
                         "data that is not a blob"),
        "blob_topic_name": (db3("t3", "UPDATE topics SET name = x'00ff';"), "wrong types"),
        "endless_view": (db3("t4", "DROP TABLE messages; CREATE VIEW messages AS WITH RECURSIVE "
                             "c(x) AS (SELECT 1 UNION ALL SELECT x + 1 FROM c) SELECT x AS id, "
                             "1 AS topic_id, x AS timestamp, x'00' AS data FROM c;"),
                         "needs the tables topics and messages"),
        "no_topics_table": (db3("t5", "DROP TABLE topics;"), "needs the tables"),
    }


def test_malformed_metadata_one_line_exit_2(tmp_path):
    cases = metadata_cases(tmp_path)
    for name, (bag, words) in cases.items():
        r = cli("info", str(bag), timeout=20)
        _one_line_error(r, "info", words, name)
    assert len(cases) == 19


def test_broken_files_and_databases_one_line_exit_2(tmp_path):
    cases = {**file_cases(tmp_path), **sqlite_cases(tmp_path)}
    for name, (path, words) in cases.items():
        r = cli("info", str(path), timeout=20)
        _one_line_error(r, "info", words, name)
    r = cli("info", "--recover", str(cases["truncated_mid_file"][0]))
    assert r.returncode == 0 and "Recovered:         yes" in r.stdout, r.stderr


def test_corrupt_or_oversized_chunks_refused_before_decompressing(tmp_path):
    """The summary reads (info works); reading messages is refused in one line, by the
    reader, by replay, and by --recover's streaming path, with bounded memory."""
    cases = chunk_cases(tmp_path)
    for name, (path, words) in cases.items():
        with pytest.raises(BagError, match="corrupt|larger than|decompresses to") as e:
            list(Bag(path).messages())
        assert words in str(e.value), (name, str(e.value))
        cut = tmp_path / f"{name}_cut.mcap"  # no footer: --recover streams the chunks
        cut.write_bytes(path.read_bytes()[:-40])
        assert list(Bag(cut, recover=True).messages()) == [], name  # stops at the bad chunk
    for name in ("zstd_frame_claims_4GiB", "zstd_payload_garbage", "lz4_payload_garbage"):
        path, words = cases[name]
        _one_line_error(cli("replay", str(path), "--rate", "100"), "replay", words, name)


def test_name_with_uri_characters_still_reads(tmp_path):
    """A .db3 path is passed to SQLite as a quoted URI: `?` and `#` in a name are just names."""
    f = sqlite_cases(tmp_path)["text_timestamp"][0]
    d = tmp_path / "we?ird#bag"
    d.mkdir()
    db = sqlite3.connect(f)
    db.execute("UPDATE messages SET timestamp = 10 WHERE id = 2")
    db.commit()
    db.close()
    f.rename(d / "x.db3")
    r = cli("info", str(d / "x.db3"))
    assert r.returncode == 0 and "Messages:          5" in r.stdout, r.stderr


def _schema_bag(path: Path, schema_name: str, topic: str = "/x") -> Path:
    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="test")
        sid = w.register_schema(schema_name, "ros2msg", b"int32 data\n")
        cid = w.register_channel(topic, "cdr", sid)
        w.add_message(cid, 1, b"\x00\x01\x00\x00\x07\x00\x00\x00", 1)
        w.finish()
    return path


HOSTILE_TYPES = ["this/msg/X", "os/msg/Path", "antigravity/msg/Fly", "numpy/msg/X",
                 "../../tmp/msg/X", "sensor_msgs/msg/__class__", "sensor_msgs/msg/Imu;import os",
                 "rclpy/msg/Node", "sensor_msgs/srv/Imu", "x" * 5000, "Sensor_msgs/msg/Imu"]


@pytest.mark.parametrize("type_name", HOSTILE_TYPES)
def test_schema_names_import_only_ros_message_packages(type_name):
    top = type_name.split("/")[0]
    before = top in sys.modules
    with pytest.raises(MsgDefError) as e:
        import_message_class(type_name)
    assert len(str(e.value)) < 300
    assert (top in sys.modules) == before, f"{top} was imported"


def test_replay_skips_hostile_schema_and_topic_names(tmp_path):
    """`this/msg/X` in a bag: replay warns, imports nothing (importing `this` would print the
    Zen of Python), and refuses the bag in one line; a topic name ROS rejects, likewise."""
    for i, (type_name, topic) in enumerate([("this/msg/X", "/x"), ("std_msgs/msg/String", "/bad name"),
                                            ("std_msgs/msg/String", "/x/../y")]):
        r = cli("replay", str(_schema_bag(tmp_path / f"s{i}.mcap", type_name, topic)))
        assert ZEN not in r.stdout + r.stderr
        _one_line_error(r, "replay", "nothing to replay")
        assert "warning: skipping" in r.stderr
    r = cli("replay", str(good_bag(tmp_path / "g")), "--remap", "/imu/data:=/bad name")
    _one_line_error(r, "replay", "not a valid ROS topic name")


def test_loop_over_an_empty_window_is_refused_not_spun(tmp_path):
    r = cli("replay", str(good_bag(tmp_path / "g")), "--loop", "--start", "1000", timeout=30)
    _one_line_error(r, "replay", "nothing to loop")


BAD_ARGS = {
    "replay": [["-r", "nan"], ["-r", "inf"], ["-r", "0"], ["-r", "-1"], ["--start", "nan"],
               ["--start", "-1"], ["--duration", "0"], ["--duration", "nan"], ["--clock", "nan"],
               ["--clock", "-5"], ["--delay", "inf"], ["--wait-for-subscribers", "-1"],
               ["--remap", "nocolon"]],
    "record": [["--max-duration", "nan"], ["--max-duration", "0"], ["--max-duration", "-1"],
               ["--chunk-interval", "0"], ["--chunk-interval", "nan"], ["--chunk-size", "0"],
               ["--qos-depth", "0"], ["--status-interval", "inf"], ["--discovery-interval", "0"],
               ["-x", "("], ["-x", "[z-a]"]],
}


@pytest.mark.parametrize("tool", list(BAD_ARGS))
def test_bad_timing_and_regex_arguments_exit_2_before_anything_starts(tmp_path, tool):
    bag = str(good_bag(tmp_path / "g"))
    for args in BAD_ARGS[tool]:
        out = tmp_path / "never"
        argv = [bag, *args] if tool == "replay" else ["-o", str(out), "/a", *args]
        r = cli(tool, *argv, timeout=20)
        _one_line_error(r, tool, "" if "nocolon" in args else args[0].lstrip("-")[:5])
        assert not out.exists(), args


@pytest.mark.parametrize("tool", ["record", "replay", "info"])
def test_help_exits_0_and_starts_nothing(tmp_path, tool):
    r = subprocess.run([str(BIN / tool), "--help"], capture_output=True,
                       text=True, timeout=30, cwd=tmp_path)
    assert r.returncode == 0 and "usage:" in r.stdout, r.stderr
    assert list(tmp_path.iterdir()) == []  # no rosbag2_<time> directory


def test_failed_metadata_write_leaves_no_tmp_file(tmp_path):
    """A file-size limit makes the metadata rewrite fail (EFBIG): the error reaches the
    caller, metadata.yaml keeps its last complete version, and no .tmp file stays behind."""
    code = """
import errno, resource, signal, sys
from wow_orin_bag.bag_writer import BagWriter
bag = BagWriter(sys.argv[1])
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))
try:
    for i in range(100):
        bag.add_topic(f"/t{i}", "sensor_msgs/msg/Imu", [])
except OSError as e:
    print("failed", errno.errorcode[e.errno], i)
"""
    out = tmp_path / "b"
    r = subprocess.run([sys.executable, "-c", code, str(out)], capture_output=True, text=True, timeout=60)
    assert r.stdout.startswith("failed EFBIG"), r.stdout + r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["b_0.mcap", "metadata.yaml"]
    meta = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert 0 < len(meta["topics_with_message_count"]) < 100
