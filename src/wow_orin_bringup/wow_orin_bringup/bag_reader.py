"""Read rosbag2 bags (ours, rosbag2's, the `rosbags` library's): MCAP or SQLite3 storage.

Every failure a user can cause (missing path, truncated or foreign file) becomes a BagError
with a sentence saying what is wrong, so the CLIs can print it and exit non-zero without a
traceback. A truncated MCAP (recorder killed) is refused unless `recover=True`, which reads
the completed chunks sequentially with mcap's streaming reader.
"""

from __future__ import annotations

import heapq
import itertools
import sqlite3
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader

MCAP_MAGIC = b"\x89MCAP0\r\n"
SQLITE_MAGIC = b"SQLite format 3\x00"
ROS_SCHEMA_ENCODINGS = {"ros2msg", "ros2idl"}
_REORDER_WINDOW_NS = 2_000_000_000


class BagError(Exception):
    """A bag cannot be read; the message says why in terms a user can act on."""


@dataclass
class TopicInfo:
    name: str
    type: str
    serialization_format: str = "cdr"
    count: int = 0
    qos: list[dict[str, Any]] = field(default_factory=list)


@dataclass
class BagInfo:
    path: Path
    storage_id: str
    files: list[Path]
    size: int
    start_ns: int
    end_ns: int
    count: int
    topics: dict[str, TopicInfo]
    complete: bool = True
    ros_distro: str = ""

    @property
    def duration_ns(self) -> int:
        return max(0, self.end_ns - self.start_ns) if self.count else 0


@dataclass(frozen=True)
class BagMessage:
    topic: str
    type: str
    log_time: int
    data: bytes


def _qos_list(value: Any) -> list[dict[str, Any]]:
    """offered_qos_profiles as a list: v9 stores a YAML list, v8 and MCAP channels a string."""
    if isinstance(value, str):
        try:
            value = yaml.safe_load(value) if value.strip() else []
        except yaml.YAMLError:
            return []
    return [q for q in value if isinstance(q, dict)] if isinstance(value, list) else []


def _magic(path: Path, n: int) -> bytes:
    with path.open("rb") as f:
        return f.read(n)


class _McapFile:
    """One .mcap storage file."""

    def __init__(self, path: Path, recover: bool) -> None:
        self.path = path
        size = path.stat().st_size
        if _magic(path, 8) != MCAP_MAGIC:
            raise BagError(f"{path} is not an MCAP file (bad magic bytes)")
        with path.open("rb") as f:
            f.seek(max(0, size - 8))
            tail_ok = size >= 16 and f.read(8) == MCAP_MAGIC
        self.complete = False
        self.channels: dict[int, Channel] = {}
        self.schemas: dict[int, Schema] = {}
        self.counts: dict[int, int] = {}
        self.start = self.end = 0
        if tail_ok:
            try:
                self._read_summary()
                self.complete = True
            except (McapError, ValueError, OSError, KeyError, EOFError, struct.error) as exc:
                if not recover:
                    raise BagError(f"{path} is corrupt: cannot read its summary ({exc})") from None
        if not self.complete:
            n = self._scan()
            if not recover:
                raise BagError(
                    f"{path} is truncated (no summary/footer; was the recorder killed?). "
                    f"{n} messages in completed chunks are recoverable: rerun with --recover")
        self._check_ros()

    def _read_summary(self) -> None:
        with self.path.open("rb") as f:
            reader = SeekingReader(f)
            header = reader.get_header()
            summary = reader.get_summary()
        if summary is None:
            raise ValueError("no summary section")
        self.profile = header.profile
        self.channels = dict(summary.channels)
        self.schemas = dict(summary.schemas)
        if summary.statistics is None:
            raise ValueError("no statistics record")
        self.counts = dict(summary.statistics.channel_message_counts)
        self.start = summary.statistics.message_start_time
        self.end = summary.statistics.message_end_time

    def _stream(self) -> Iterator[Schema | Channel | Message]:
        """Records of the completed part of the file, in file order; stops at truncation."""
        with self.path.open("rb") as f:
            try:
                for record in StreamReader(f, validate_crcs=True).records:
                    if isinstance(record, Schema | Channel | Message):
                        yield record
            except (McapError, ValueError, EOFError, OSError, KeyError, struct.error):
                return  # the partial record at the end of a killed recording

    def _scan(self) -> int:
        """Recover mode: collect channels and counts from the completed chunks."""
        self.profile = "ros2"
        self.start, self.end = 2**64, 0
        for record in self._stream():
            if isinstance(record, Schema):
                self.schemas[record.id] = record
            elif isinstance(record, Channel):
                self.channels[record.id] = record
            else:
                self.counts[record.channel_id] = self.counts.get(record.channel_id, 0) + 1
                self.start = min(self.start, record.log_time)
                self.end = max(self.end, record.log_time)
        if not self.counts:
            self.start = self.end = 0
        return sum(self.counts.values())

    def _check_ros(self) -> None:
        for ch in self.channels.values():
            schema = self.schemas.get(ch.schema_id)
            if ch.message_encoding != "cdr" or schema is None or \
                    schema.encoding not in ROS_SCHEMA_ENCODINGS:
                enc = schema.encoding if schema else "none"
                raise BagError(
                    f"{self.path} is not a ROS 2 bag: topic {ch.topic} has message encoding "
                    f"{ch.message_encoding!r} and schema encoding {enc!r} (expected cdr/ros2msg)")

    def topics(self) -> dict[str, TopicInfo]:
        out: dict[str, TopicInfo] = {}
        for cid, ch in self.channels.items():
            t = out.setdefault(ch.topic, TopicInfo(ch.topic, self.schemas[ch.schema_id].name,
                                                   "cdr", 0,
                                                   _qos_list(ch.metadata.get(
                                                       "offered_qos_profiles", ""))))
            t.count += self.counts.get(cid, 0)
        return out

    def messages(self, topics: set[str] | None, start: int | None,
                 end: int | None) -> Iterator[BagMessage]:
        """Messages in log-time order, filtered by topic and [start, end)."""
        if self.complete:
            with self.path.open("rb") as f:
                reader = SeekingReader(f, validate_crcs=True)
                try:
                    for schema, ch, msg in reader.iter_messages(
                            topics=list(topics) if topics is not None else None,
                            start_time=start, end_time=end, log_time_order=True):
                        yield BagMessage(ch.topic, schema.name if schema else "", msg.log_time,
                                         msg.data)
                except (McapError, ValueError, struct.error) as exc:
                    raise BagError(f"{self.path} is corrupt: {exc}") from None
            return
        yield from _reorder(self._recovered(topics, start, end))

    def _recovered(self, topics: set[str] | None, start: int | None,
                   end: int | None) -> Iterator[BagMessage]:
        channels: dict[int, Channel] = {}
        schemas: dict[int, Schema] = {}
        for record in self._stream():
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            else:
                ch = channels.get(record.channel_id)
                if ch is None or (topics is not None and ch.topic not in topics):
                    continue
                if (start is not None and record.log_time < start) or \
                        (end is not None and record.log_time >= end):
                    continue
                schema = schemas.get(ch.schema_id)
                yield BagMessage(ch.topic, schema.name if schema else "", record.log_time,
                                 record.data)


def _reorder(messages: Iterable[BagMessage]) -> Iterator[BagMessage]:
    """Sort a nearly sorted stream (arrival order) by log time with a bounded window."""
    heap: list[tuple[int, int, BagMessage]] = []
    counter = itertools.count()
    for m in messages:
        heapq.heappush(heap, (m.log_time, next(counter), m))
        while heap and heap[0][0] < m.log_time - _REORDER_WINDOW_NS:
            yield heapq.heappop(heap)[2]
    while heap:
        yield heapq.heappop(heap)[2]


class _SqliteFile:
    """One rosbag2 .db3 storage file (rosbag2's default before Iron, `rosbags`' default)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.complete = True
        if _magic(path, 16) != SQLITE_MAGIC:
            raise BagError(f"{path} is not an SQLite3 bag file (bad magic bytes)")
        try:
            self._db = sqlite3.connect(f"file:{path}?mode=ro", uri=True, check_same_thread=False)
            cols = {r[1] for r in self._db.execute("PRAGMA table_info(topics)")}
            qos_col = "offered_qos_profiles" if "offered_qos_profiles" in cols else "''"
            rows = self._db.execute(
                f"SELECT id, name, type, serialization_format, {qos_col} FROM topics").fetchall()
            self._topics = {r[0]: TopicInfo(r[1], r[2], r[3], 0, _qos_list(r[4])) for r in rows}
            for tid, n in self._db.execute(
                    "SELECT topic_id, COUNT(*) FROM messages GROUP BY topic_id"):
                if tid in self._topics:
                    self._topics[tid].count = n
            self.start, self.end = self._db.execute(
                "SELECT MIN(timestamp), MAX(timestamp) FROM messages").fetchone()
        except sqlite3.Error as exc:
            raise BagError(f"{path} is not a readable rosbag2 SQLite3 bag: {exc}") from None
        self.start = self.start or 0
        self.end = self.end or 0
        for t in self._topics.values():
            if t.serialization_format != "cdr":
                raise BagError(f"{path}: topic {t.name} is serialized as "
                               f"{t.serialization_format!r}, not cdr")

    def topics(self) -> dict[str, TopicInfo]:
        return {t.name: t for t in self._topics.values()}

    def messages(self, topics: set[str] | None, start: int | None,
                 end: int | None) -> Iterator[BagMessage]:
        query = "SELECT topic_id, timestamp, data FROM messages WHERE timestamp >= ? " \
                "AND timestamp < ? ORDER BY timestamp, id"
        try:
            for tid, ts, data in self._db.execute(query, (start or 0, end or 2**63 - 1)):
                t = self._topics.get(tid)
                if t is None or (topics is not None and t.name not in topics):
                    continue
                yield BagMessage(t.name, t.type, ts, bytes(data))
        except sqlite3.Error as exc:
            raise BagError(f"{self.path} is corrupt: {exc}") from None


class Bag:
    """A bag on disk: a rosbag2 directory, or a single .mcap/.db3 file."""

    def __init__(self, path: str | Path, recover: bool = False) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise BagError(f"no bag at {self.path}: path does not exist")
        self.metadata: dict[str, Any] = {}
        files = self._files()
        self.storage_id = "mcap"
        self._storages: list[_McapFile | _SqliteFile] = []
        for f in files:
            head = _magic(f, 16)
            if head.startswith(MCAP_MAGIC):
                self._storages.append(_McapFile(f, recover))
            elif head == SQLITE_MAGIC:
                self.storage_id = "sqlite3"
                self._storages.append(_SqliteFile(f))
            else:
                raise BagError(f"{f} is neither an MCAP nor an SQLite3 rosbag2 file")
        self.files = files

    def _files(self) -> list[Path]:
        if self.path.is_file():
            if self.path.name == "metadata.yaml":
                self.path = self.path.parent
            else:
                return [self.path]
        meta = self.path / "metadata.yaml"
        if meta.is_file():
            try:
                doc = yaml.safe_load(meta.read_text())
                self.metadata = doc["rosbag2_bagfile_information"]
                rel = self.metadata.get("relative_file_paths") or []
            except (yaml.YAMLError, KeyError, TypeError, UnicodeDecodeError) as exc:
                raise BagError(f"{meta} is not a rosbag2 metadata file ({exc})") from None
            if self.metadata.get("compression_mode"):
                raise BagError(f"{self.path}: rosbag2 file/message compression "
                               f"({self.metadata['compression_mode']}) is not supported")
            files = [self.path / r for r in rel]
            missing = [str(f) for f in files if not f.is_file()]
            if missing:
                raise BagError(f"{self.path}: metadata.yaml lists missing files: "
                               f"{', '.join(missing)}")
            if files:
                return files
        files = sorted(self.path.glob("*.mcap")) + sorted(self.path.glob("*.db3"))
        if not files:
            raise BagError(f"{self.path} is not a bag: no metadata.yaml, .mcap or .db3 files")
        return files

    @property
    def complete(self) -> bool:
        return all(s.complete for s in self._storages)

    def info(self) -> BagInfo:
        topics: dict[str, TopicInfo] = {}
        for s in self._storages:
            for name, t in s.topics().items():
                if name in topics:
                    topics[name].count += t.count
                else:
                    topics[name] = TopicInfo(t.name, t.type, t.serialization_format, t.count,
                                             list(t.qos))
        if self.metadata:  # QoS from metadata.yaml where the storage had none (sqlite v9)
            for entry in self.metadata.get("topics_with_message_count") or []:
                tm = entry.get("topic_metadata", {}) if isinstance(entry, dict) else {}
                t = topics.get(tm.get("name"))
                if t is not None and not t.qos:
                    t.qos = _qos_list(tm.get("offered_qos_profiles", []))
        counted = [s for s in self._storages if sum(t.count for t in s.topics().values())]
        return BagInfo(
            path=self.path, storage_id=self.storage_id, files=self.files,
            size=sum(f.stat().st_size for f in self.files),
            start_ns=min((s.start for s in counted), default=0),
            end_ns=max((s.end for s in counted), default=0),
            count=sum(t.count for t in topics.values()), topics=topics,
            complete=self.complete, ros_distro=str(self.metadata.get("ros_distro", "")))

    def messages(self, topics: Iterable[str] | None = None, start: int | None = None,
                 end: int | None = None) -> Iterator[BagMessage]:
        """All messages in log-time order (merged across storage files)."""
        wanted = set(topics) if topics is not None else None
        streams = [s.messages(wanted, start, end) for s in self._storages]
        if len(streams) == 1:
            yield from streams[0]
        else:
            yield from heapq.merge(*streams, key=lambda m: m.log_time)
