"""Read rosbag2 bags (ours, rosbag2's, the `rosbags` library's): MCAP or SQLite3 storage.

Every failure a user or a broken file can cause (missing path, truncated or foreign file,
wrong-typed metadata, a corrupt or oversized chunk, a database with text timestamps) becomes
a BagError with one sentence saying what is wrong, so the CLIs print it and exit 2 without a
traceback. Files named by metadata.yaml must lie inside the bag directory. Untrusted values
appear in messages shortened (reprlib), never whole. A truncated MCAP (recorder killed) is
refused unless `recover=True`, which reads the completed chunks sequentially.
"""

from __future__ import annotations

import heapq
import itertools
import sqlite3
import struct
import urllib.parse
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import lz4.frame
import yaml
import zstandard
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from wow_orin_runtime.argtypes import short

MCAP_MAGIC = b"\x89MCAP0\r\n"
SQLITE_MAGIC = b"SQLite format 3\x00"
ROS_SCHEMA_ENCODINGS = {"ros2msg", "ros2idl"}
_REORDER_WINDOW_NS = 2_000_000_000
INT64_MAX = 2**63 - 1
MAX_METADATA_BYTES = 16 << 20   # rosbag2 writes a few kB per topic
MAX_CHUNK_BYTES = 256 << 20     # uncompressed; writers use 1-8 MiB (a zstd bomb is refused)
MAX_FILES = 10_000              # storage files of one bag (rosbag2 splits make hundreds)
_LZ4_MAX_RATIO = 255            # lz4's worst-case expansion, for frames without a content size
_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml bounds nesting depth


def _cause(exc: BaseException) -> str:
    """An exception from a parser of untrusted bytes, as a short clause for a BagError."""
    text = str(exc)
    return f"{type(exc).__name__}: {text[:200]}" if text else type(exc).__name__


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
        if len(value) > 1 << 20:
            return []
        try:
            value = yaml.load(value, Loader=_YAML_LOADER) if value.strip() else []
        except (yaml.YAMLError, RecursionError):
            return []
    return [q for q in value if isinstance(q, dict)] if isinstance(value, list) else []


def _magic(path: Path, n: int) -> bytes:
    with path.open("rb") as f:
        return f.read(n)


class _McapFile:
    """One .mcap storage file."""

    def __init__(self, path: Path, recover: bool) -> None:
        self.path = path
        self.size = size = path.stat().st_size
        if _magic(path, 8) != MCAP_MAGIC:
            raise BagError(f"{path} is not an MCAP file (bad magic bytes)")
        with path.open("rb") as f:
            f.seek(max(0, size - 8))
            tail_ok = size >= 16 and f.read(8) == MCAP_MAGIC
        self.complete = False
        self.channels: dict[int, Channel] = {}
        self.schemas: dict[int, Schema] = {}
        self.counts: dict[int, int] = {}
        self.chunk_indexes: list[Any] = []
        self.start = self.end = 0
        if tail_ok:
            try:
                self._read_summary()
                self.complete = True
            except Exception as exc:  # noqa: BLE001 - any parser failure on untrusted bytes
                if not recover:
                    raise BagError(f"{path} is corrupt: cannot read its summary "
                                   f"({_cause(exc)})") from None
        if not self.complete:
            n = self._scan()
            if not recover:
                raise BagError(
                    f"{path} is truncated (no summary/footer; was the recorder killed?). "
                    f"{n} messages in completed chunks are recoverable: rerun with --recover")
        self._check_ros()

    def _read_summary(self) -> None:
        with self.path.open("rb") as f:
            reader = SeekingReader(f, record_size_limit=MAX_METADATA_BYTES)
            header = reader.get_header()
            summary = reader.get_summary()
        if summary is None:
            raise ValueError("no summary section")
        self.profile = header.profile
        self.channels = dict(summary.channels)
        self.schemas = dict(summary.schemas)
        self.chunk_indexes = list(summary.chunk_indexes)
        if summary.statistics is None:
            raise ValueError("no statistics record")
        self.counts = dict(summary.statistics.channel_message_counts)
        self.start = summary.statistics.message_start_time
        self.end = summary.statistics.message_end_time

    def _check_chunk(self, where: int, compression: str, uncompressed_size: int,
                     data_length: int, head: bytes) -> None:
        """Refuse a chunk whose decompression would be unbounded, before mcap decompresses
        it: zstd trusts the frame's content size, lz4 grows its buffer as it goes."""
        what = f"{self.path} is corrupt: " + (f"the chunk at byte {where}" if where >= 0 else "a chunk")
        if compression not in ("", "zstd", "lz4"):
            raise BagError(f"{what} has unsupported compression {short(compression)}")
        if uncompressed_size > MAX_CHUNK_BYTES or data_length > MAX_CHUNK_BYTES:
            raise BagError(f"{what} is larger than {MAX_CHUNK_BYTES >> 20} MiB")
        if data_length > self.size:
            raise BagError(f"{what} extends past the end of the file")
        if compression == "zstd":
            try:
                content = zstandard.frame_content_size(head)
            except zstandard.ZstdError as exc:
                raise BagError(f"{what} is not a zstd frame ({_cause(exc)})") from None
            if content > MAX_CHUNK_BYTES:
                raise BagError(f"{what} decompresses to {content} bytes (more than "
                               f"{MAX_CHUNK_BYTES >> 20} MiB)")
        elif compression == "lz4":
            try:
                content = int(lz4.frame.get_frame_info(head).get("content_size") or 0)
            except (RuntimeError, ValueError) as exc:
                raise BagError(f"{what} is not an lz4 frame ({_cause(exc)})") from None
            # Without a content size, lz4 grows its output as it goes: bound the worst case.
            worst, limit = (content, MAX_CHUNK_BYTES) if content else \
                (data_length * _LZ4_MAX_RATIO, 4 * MAX_CHUNK_BYTES)
            if worst > limit:
                raise BagError(f"{what} may decompress to {worst} bytes (more than "
                               f"{limit >> 20} MiB)")

    def _check_indexed_chunks(self, f: Any) -> None:
        """Every chunk the summary indexes: its header read and checked in place."""
        fmt = struct.Struct("<BQQQQII")
        for ci in self.chunk_indexes:
            off = ci.chunk_start_offset
            f.seek(off)
            raw = f.read(fmt.size)
            if len(raw) < fmt.size:
                raise BagError(f"{self.path} is corrupt: a chunk index points past the end "
                               f"of the file (byte {off})")
            opcode, _length, _s, _e, usize, _crc, clen = fmt.unpack(raw)
            if opcode != 0x06 or clen > 64:
                raise BagError(f"{self.path} is corrupt: no chunk at byte {off}, where the "
                               f"summary indexes one")
            compression = f.read(clen).decode("utf-8", "replace")
            (dlen,) = struct.unpack("<Q", f.read(8).ljust(8, b"\0"))
            self._check_chunk(off, compression, usize, dlen, f.read(32))

    def _stream(self) -> Iterator[Schema | Channel | Message]:
        """Records of the completed part of the file, in file order; stops at truncation
        (or at the first corrupt chunk: what follows it cannot be trusted either)."""
        with self.path.open("rb") as f:
            try:
                for record in StreamReader(f, emit_chunks=True, validate_crcs=True,
                                           record_size_limit=MAX_CHUNK_BYTES).records:
                    if isinstance(record, Chunk):
                        self._check_chunk(-1, record.compression, record.uncompressed_size,
                                          len(record.data), record.data[:32])
                        for inner in breakup_chunk(record, validate_crc=True):
                            if isinstance(inner, Schema | Channel | Message):
                                yield inner
                    elif isinstance(record, Schema | Channel | Message):
                        yield record
            except BagError:
                return
            except Exception:  # noqa: BLE001 - the partial record a killed recording leaves
                return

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
                    f"{self.path} is not a ROS 2 bag: topic {short(ch.topic)} has message "
                    f"encoding {short(ch.message_encoding)} and schema encoding {short(enc)} "
                    f"(expected cdr/ros2msg)")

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
                try:
                    reader = SeekingReader(f, validate_crcs=True,
                                           record_size_limit=MAX_CHUNK_BYTES)
                    self._check_indexed_chunks(f)  # the reader seeks to each chunk itself
                    for schema, ch, msg in reader.iter_messages(
                            topics=list(topics) if topics is not None else None,
                            start_time=start, end_time=end, log_time_order=True):
                        yield BagMessage(ch.topic, schema.name if schema else "", msg.log_time,
                                         msg.data)
                except BagError:
                    raise
                except Exception as exc:  # noqa: BLE001 - any parser failure on untrusted bytes
                    raise BagError(f"{self.path} is corrupt: {_cause(exc)}") from None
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
    """One rosbag2 .db3 storage file (rosbag2's default before Iron, `rosbags`' default).

    Read only, `trusted_schema` off, `topics` and `messages` must be tables (a view could
    run an endless recursive query), and every column must have rosbag2's type: a text
    timestamp or a text payload is refused here, not met half-way through a replay."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.complete = True
        if _magic(path, 16) != SQLITE_MAGIC:
            raise BagError(f"{path} is not an SQLite3 bag file (bad magic bytes)")
        uri = "file:" + urllib.parse.quote(str(path.resolve())) + "?mode=ro"
        try:
            self._db = sqlite3.connect(uri, uri=True, check_same_thread=False)
            self._db.execute("PRAGMA trusted_schema = OFF")
            self._db.execute("PRAGMA query_only = ON")
            kinds = dict(self._db.execute(
                "SELECT name, type FROM sqlite_master WHERE name IN ('topics', 'messages')"))
            if kinds != {"topics": "table", "messages": "table"}:
                raise BagError(f"{path} is not a readable rosbag2 SQLite3 bag: it needs the "
                               f"tables topics and messages, has {short(kinds)}")
            cols = {r[1] for r in self._db.execute("PRAGMA table_info(topics)")}
            qos_col = "offered_qos_profiles" if "offered_qos_profiles" in cols else "''"
            rows = self._db.execute(
                f"SELECT id, name, type, serialization_format, {qos_col} FROM topics").fetchall()
            for r in rows:
                if not (isinstance(r[0], int) and all(isinstance(v, str) for v in r[1:4])):
                    raise BagError(f"{path} is corrupt: a row of its topics table has the "
                                   f"wrong types {short(r[:4])} (want id, name, type, format)")
            (bad,) = self._db.execute(
                "SELECT COUNT(*) FROM messages WHERE typeof(topic_id) != 'integer' "
                "OR typeof(timestamp) != 'integer' OR typeof(data) != 'blob'").fetchone()
            if bad:
                raise BagError(f"{path} is corrupt: {bad} messages have a topic_id or "
                               f"timestamp that is not an integer, or data that is not a blob")
            self._topics = {r[0]: TopicInfo(r[1], r[2], r[3], 0, _qos_list(r[4])) for r in rows}
            for tid, n in self._db.execute(
                    "SELECT topic_id, COUNT(*) FROM messages GROUP BY topic_id"):
                if tid in self._topics:
                    self._topics[tid].count = n
            self.start, self.end = self._db.execute(
                "SELECT MIN(timestamp), MAX(timestamp) FROM messages").fetchone()
        except sqlite3.Error as exc:
            raise BagError(f"{path} is not a readable rosbag2 SQLite3 bag: "
                           f"{_cause(exc)}") from None
        self.start = self.start or 0
        self.end = self.end or 0
        for t in self._topics.values():
            if t.serialization_format != "cdr":
                raise BagError(f"{path}: topic {short(t.name)} is serialized as "
                               f"{short(t.serialization_format)}, not cdr")

    def topics(self) -> dict[str, TopicInfo]:
        return {t.name: t for t in self._topics.values()}

    def messages(self, topics: set[str] | None, start: int | None,
                 end: int | None) -> Iterator[BagMessage]:
        query = "SELECT topic_id, timestamp, data FROM messages WHERE timestamp >= ? " \
                "AND timestamp < ? ORDER BY timestamp, id"
        lo = -INT64_MAX - 1 if start is None else max(-INT64_MAX - 1, min(start, INT64_MAX))
        hi = INT64_MAX if end is None else max(-INT64_MAX - 1, min(end, INT64_MAX))
        try:
            for tid, ts, data in self._db.execute(query, (lo, hi)):
                t = self._topics.get(tid)
                if t is None or (topics is not None and t.name not in topics):
                    continue
                yield BagMessage(t.name, t.type, ts, bytes(data))
        except sqlite3.Error as exc:
            raise BagError(f"{self.path} is corrupt: {_cause(exc)}") from None


def _typed(meta: Path, info: dict[str, Any], key: str, kind: type | tuple[type, ...],
           item: type | None = None) -> Any:
    """metadata field `key` (None if absent) after checking its type, or a BagError."""
    value = info.get(key)
    if value is None:
        return None
    of_kind = isinstance(value, kind)  # not narrowing `value`: with `item` it is iterable
    if not of_kind or (item is not None and not all(isinstance(v, item) for v in value)):
        want = kind.__name__ if isinstance(kind, type) else "/".join(k.__name__ for k in kind)
        if item is not None:
            want += f" of {item.__name__}"
        raise BagError(f"{meta}: field {key} must be a {want}, got {short(value)}")
    return value


def load_metadata(meta: Path) -> dict[str, Any]:
    """rosbag2_bagfile_information of a metadata.yaml, with the fields we use type-checked."""
    try:
        if meta.stat().st_size > MAX_METADATA_BYTES:
            raise BagError(f"{meta} is larger than {MAX_METADATA_BYTES >> 20} MiB: not a "
                           f"rosbag2 metadata file")
        doc = yaml.load(meta.read_text(encoding="utf-8"), Loader=_YAML_LOADER)
    except (yaml.YAMLError, UnicodeDecodeError, RecursionError, OSError) as exc:
        raise BagError(f"{meta} is not a rosbag2 metadata file ({_cause(exc)})") from None
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise BagError(f"{meta} is not a rosbag2 metadata file (no "
                       f"rosbag2_bagfile_information mapping)")
    _typed(meta, info, "relative_file_paths", list, str)
    _typed(meta, info, "compression_mode", str)
    _typed(meta, info, "compression_format", str)
    _typed(meta, info, "ros_distro", str)
    for entry in _typed(meta, info, "topics_with_message_count", list, dict) or []:
        tm = entry.get("topic_metadata")
        if not isinstance(tm, dict) or not isinstance(tm.get("name"), str):
            raise BagError(f"{meta}: each topics_with_message_count entry needs a "
                           f"topic_metadata mapping with a name, got {short(entry)}")
    return info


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
            try:
                head = _magic(f, 16)
            except OSError as exc:
                raise BagError(f"cannot read {f}: {_cause(exc)}") from None
            if head.startswith(MCAP_MAGIC):
                self._storages.append(_McapFile(f, recover))
            elif head == SQLITE_MAGIC:
                self.storage_id = "sqlite3"
                self._storages.append(_SqliteFile(f))
            else:
                raise BagError(f"{f} is neither an MCAP nor an SQLite3 rosbag2 file")
        self.files = files

    def _inside(self, files: list[Path]) -> list[Path]:
        """The bag's storage files, each a regular file inside the bag directory (after
        symlinks): metadata.yaml must not point a reader at /etc or ../other_bag."""
        root = self.path.resolve()
        for f in files:
            real = f.resolve()
            if real != root and root not in real.parents:
                raise BagError(f"{self.path}: storage file {short(str(f.relative_to(self.path)))} "
                               f"lies outside the bag directory")
        missing = [f for f in files if not f.is_file()]
        if missing:
            raise BagError(f"{self.path}: metadata.yaml lists missing files: "
                           f"{short(', '.join(f.name for f in missing))}")
        return files

    def _files(self) -> list[Path]:
        if self.path.is_file():
            if self.path.name == "metadata.yaml":
                self.path = self.path.parent
            else:
                return [self.path]
        meta = self.path / "metadata.yaml"
        if meta.is_file():
            self.metadata = load_metadata(meta)
            if self.metadata.get("compression_mode"):
                raise BagError(f"{self.path}: rosbag2 file/message compression "
                               f"({short(self.metadata['compression_mode'])}) is not supported")
            rel = self.metadata.get("relative_file_paths") or []
            if any(not r or "\0" in r or Path(r).is_absolute() for r in rel):
                raise BagError(f"{self.path}: metadata.yaml relative_file_paths must be "
                               f"relative file names, got {short(rel)}")
            if len(set(rel)) != len(rel) or len(rel) > MAX_FILES:
                raise BagError(f"{self.path}: metadata.yaml relative_file_paths must name at "
                               f"most {MAX_FILES} distinct files, got {len(rel)} entries")
            if rel:
                return self._inside([self.path / r for r in rel])
        files = [f for f in sorted(self.path.glob("*.mcap")) + sorted(self.path.glob("*.db3"))
                 if f.is_file()]
        if not files:
            raise BagError(f"{self.path} is not a bag: no metadata.yaml, .mcap or .db3 files")
        return self._inside(files)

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
                tm = entry["topic_metadata"]  # a mapping with a name: load_metadata checked
                known = topics.get(tm["name"])
                if known is not None and not known.qos:
                    known.qos = _qos_list(tm.get("offered_qos_profiles", []))
        counted = [s for s in self._storages if sum(t.count for t in s.topics().values())]
        return BagInfo(
            path=self.path, storage_id=self.storage_id, files=self.files,
            size=sum(f.stat().st_size for f in self.files),
            start_ns=min((s.start for s in counted), default=0),
            end_ns=max((s.end for s in counted), default=0),
            count=sum(t.count for t in topics.values()), topics=topics,
            complete=self.complete, ros_distro=self.metadata.get("ros_distro") or "")

    def messages(self, topics: Iterable[str] | None = None, start: int | None = None,
                 end: int | None = None) -> Iterator[BagMessage]:
        """All messages in log-time order (merged across storage files)."""
        wanted = set(topics) if topics is not None else None
        if start is not None:
            start = max(0, min(start, INT64_MAX))
        if end is not None:
            end = max(0, min(end, INT64_MAX))
        streams = [s.messages(wanted, start, end) for s in self._storages]
        if len(streams) == 1:
            yield from streams[0]
        else:
            yield from heapq.merge(*streams, key=lambda m: m.log_time)
