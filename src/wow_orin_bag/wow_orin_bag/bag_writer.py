"""rosbag2-layout MCAP bag writer: NAME/metadata.yaml + NAME/NAME_0.mcap.

Why our own chunk policy: mcap's Writer buffers a chunk until it is full and its stream is
buffered, so a killed process loses more than it must. Here each chunk is closed after
`chunk_bytes` or `chunk_interval_s`, whichever comes first, and written with one unbuffered
write() straight to the kernel: a SIGKILL leaves every completed chunk (with its schemas,
channels and message index) on disk, readable with mcap's streaming reader. metadata.yaml is
rewritten (atomically: a temporary file, removed again if writing it fails, then a rename)
as chunks complete, so it always describes what is on disk.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, cast

import yaml
from mcap.writer import CompressionType, IndexType, Writer

from .msgdefs import message_definition

LIBRARY = "wow_orin_bag/0.1.0 (mcap-python)"
ROSBAG2_VERSION = 9
COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}
_MESSAGE_OVERHEAD = 31  # opcode, length, channel id, sequence, two times: bytes per record


class _DirectFile:
    """Unbuffered binary file with the write/tell/flush mcap's Writer needs."""

    def __init__(self, path: Path) -> None:
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._pos = 0

    def write(self, data: bytes | memoryview) -> int:
        view = memoryview(data)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]
        self._pos += len(data)
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        """Nothing buffered here; data is in the kernel after write()."""

    def close(self) -> None:
        os.close(self._fd)


@dataclass
class _Topic:
    name: str
    type: str
    qos: list[dict[str, Any]]
    type_hash: str
    channel_id: int
    count: int = 0      # on disk (completed chunks)
    pending: int = 0    # in the open chunk


@dataclass
class _Times:
    start: int | None = None
    end: int = 0
    pending_start: int | None = None
    pending_end: int = 0
    topics: dict[str, _Topic] = field(default_factory=dict)


class BagWriter:
    """Write CDR messages into a new rosbag2 MCAP bag directory."""

    def __init__(self, bag_dir: str | os.PathLike[str], compression: str = "zstd",
                 chunk_bytes: int = 1 << 20, chunk_interval_s: float = 1.0) -> None:
        self.path = Path(bag_dir)
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression must be one of {sorted(COMPRESSIONS)}")
        if self.path.exists():
            raise FileExistsError(f"output bag {self.path} already exists")
        self.path.mkdir(parents=True)
        self.file_name = f"{self.path.name}_0.mcap"
        self._file = _DirectFile(self.path / self.file_name)
        # _DirectFile has the write/tell/flush that the Writer uses, not all of IO's methods.
        self._mcap = Writer(cast(IO[bytes], self._file), chunk_size=1 << 62, compression=COMPRESSIONS[compression],
                            index_types=IndexType.ALL)
        self._mcap.start(profile="ros2", library=LIBRARY)
        self._compression = compression
        self._chunk_bytes = chunk_bytes
        self._chunk_interval_s = chunk_interval_s
        self._pending_bytes = 0
        self._last_chunk = time.monotonic()
        self._schemas: dict[str, int] = {}
        self._state = _Times()
        self._closed = False
        self._write_metadata()

    @property
    def topics(self) -> dict[str, _Topic]:
        return self._state.topics

    def add_topic(self, name: str, type_name: str, qos: list[dict[str, Any]],
                  type_hash: str = "") -> int:
        """Register a topic (schema once per type); returns the channel id for write()."""
        if name in self._state.topics:
            return self._state.topics[name].channel_id
        if type_name not in self._schemas:
            self._schemas[type_name] = self._mcap.register_schema(
                name=type_name, encoding="ros2msg",
                data=message_definition(type_name).encode())
        channel_id = self._mcap.register_channel(
            topic=name, message_encoding="cdr", schema_id=self._schemas[type_name],
            metadata={"offered_qos_profiles": yaml.safe_dump(qos, sort_keys=False).strip(),
                      "topic_type_hash": type_hash})
        self._state.topics[name] = _Topic(name, type_name, qos, type_hash, channel_id)
        self._write_metadata()
        return channel_id

    def write(self, topic: str, log_time: int, publish_time: int, data: bytes,
              sequence: int = 0) -> None:
        """Append one message to the open chunk; closes the chunk when it is big enough."""
        t = self._state.topics[topic]
        self._mcap.add_message(t.channel_id, log_time, data, publish_time,
                               sequence & 0xFFFFFFFF)
        t.pending += 1
        s = self._state
        if s.pending_start is None or log_time < s.pending_start:
            s.pending_start = log_time
        if log_time > s.pending_end:
            s.pending_end = log_time
        self._pending_bytes += len(data) + _MESSAGE_OVERHEAD
        if self._pending_bytes >= self._chunk_bytes:
            self.flush()

    def tick(self) -> None:
        """Call periodically: closes the open chunk once it is `chunk_interval_s` old."""
        if self._pending_bytes and time.monotonic() - self._last_chunk >= self._chunk_interval_s:
            self.flush()

    def flush(self) -> None:
        """Complete the open chunk and write it (one write per record group) to the file."""
        self._last_chunk = time.monotonic()
        if not self._pending_bytes:
            return
        self._mcap.flush()
        self._pending_bytes = 0
        s = self._state
        for t in s.topics.values():
            t.count += t.pending
            t.pending = 0
        if s.pending_start is not None:
            s.start = s.pending_start if s.start is None else min(s.start, s.pending_start)
            s.end = max(s.end, s.pending_end)
        s.pending_start, s.pending_end = None, 0
        self._write_metadata()

    def close(self) -> None:
        """Write the last chunk, the summary/index section and the final metadata.yaml."""
        if self._closed:
            return
        self.flush()
        self._mcap.finish()
        self._file.close()
        self._closed = True
        self._write_metadata()

    @property
    def message_count(self) -> int:
        return sum(t.count + t.pending for t in self._state.topics.values())

    def _write_metadata(self) -> None:
        s = self._state
        start = s.start or 0
        duration = max(0, s.end - start) if s.start is not None else 0
        count = sum(t.count for t in s.topics.values())
        info = {
            "version": ROSBAG2_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": [
                {"topic_metadata": {"name": t.name, "type": t.type,
                                    "serialization_format": "cdr",
                                    "offered_qos_profiles": t.qos,
                                    "type_description_hash": t.type_hash},
                 "message_count": t.count}
                for t in s.topics.values()],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.file_name],
            "files": [{"path": self.file_name,
                       "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": duration},
                       "message_count": count}],
            "custom_data": {"chunk_compression": self._compression,
                            "complete": "true" if self._closed else "false"},
            "ros_distro": "jazzy",
        }
        text = yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False)
        fd, tmp = tempfile.mkstemp(prefix=".metadata.", suffix=".yaml.tmp", dir=self.path)
        try:
            os.fchmod(fd, 0o644)  # mkstemp's 0600 would make metadata.yaml private
            with os.fdopen(fd, "w") as f:
                f.write(text)
            os.replace(tmp, self.path / "metadata.yaml")
        except BaseException:  # a full disk, a file-size limit, a signal: no stray .tmp file
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
