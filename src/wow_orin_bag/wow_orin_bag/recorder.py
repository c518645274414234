"""`wow-orin-bag record -o NAME [TOPIC ...] [--all]` (= `ros2 run wow_orin_bag record`): record to MCAP.

Why not rclpy's executor: one Python callback per message tops out far below the sensor
rates we record. Subscriptions here are raw (CDR bytes, never deserialized) and are drained
in a loop over a wait set: each wake-up takes every queued message with the C-level take,
and hands the batch to a writer thread that builds and compresses MCAP chunks (zstd/lz4
release the GIL, so DDS keeps being drained meanwhile). The process runs on
wow_orin_runtime.lifecycle: SIGINT or SIGTERM at any moment ends the recording, writes the
last chunk and the summary, and exits 0, so the bag is complete.
"""

from __future__ import annotations

import argparse
import queue
import re
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rclpy.callback_groups import CallbackGroup
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node

from wow_orin_runtime.argtypes import ArgumentParser, number, regex
from wow_orin_runtime.lifecycle import run_node, stop_event

from .bag_reader import MAX_CHUNK_BYTES
from .bag_writer import COMPRESSIONS, BagWriter
from .msgdefs import MsgDefError, import_message_class, message_definition
from .qos import qos_to_dict, subscription_qos
from .rosargs import NO_PARAMETERS, command_name, split_ros_args

_MAX_BATCH = 4096  # per subscription per wake-up, so one flooding topic cannot starve others


class _DrainedHere(CallbackGroup):
    """The recorder's subscriptions: drained by its own wait-set loop, so the executor that
    run_node spins for the node (parameter services) must never take their messages."""

    def can_execute(self, entity: Any) -> bool:
        return False

    def beginning_execution(self, entity: Any) -> bool:
        return False

    def ending_execution(self, entity: Any) -> None:
        pass


MessageClass = type  # a ROS message class; inside _Sub, `type` is the field (the type name)


@dataclass
class _Sub:
    topic: str
    type: str
    sub: Any
    msg_type: MessageClass
    publishers: int
    received: int = 0
    lost_events: int = 0
    seq_gaps: int = 0
    last_seq: int | None = None

    @property
    def drops(self) -> int:
        return max(self.lost_events, self.seq_gaps)


class _WriterThread(threading.Thread):
    """Owns the BagWriter: topic registrations and message batches arrive in order on a queue."""

    def __init__(self, bag: BagWriter) -> None:
        super().__init__(name="bag-writer", daemon=True)
        self.bag = bag
        self.queue: queue.SimpleQueue[tuple[Any, ...]] = queue.SimpleQueue()
        self.written = 0
        self.error: BaseException | None = None

    def run(self) -> None:
        bag = self.bag
        try:
            while True:
                try:
                    item = self.queue.get(timeout=0.1)
                except queue.Empty:
                    bag.tick()
                    continue
                kind = item[0]
                if kind == "msgs":
                    write = bag.write
                    for topic, data, log_time, pub_time, seq in item[1]:
                        write(topic, log_time, pub_time, data, seq)
                    self.written += len(item[1])
                    bag.tick()
                elif kind == "topic":
                    bag.add_topic(*item[1:])
                elif kind == "stop":
                    break
        except BaseException as exc:  # reported by the main thread, which owns the exit code
            self.error = exc
        finally:
            try:
                bag.close()
            except Exception as exc:  # noqa: BLE001 - keep the first error
                self.error = self.error or exc


class Recorder:
    """Discovers topics, subscribes with matching QoS, drains them into the writer thread."""

    def __init__(self, node: Node, bag: BagWriter, topics: list[str], record_all: bool,
                 exclude: re.Pattern[str] | None, depth: int) -> None:
        self.node = node
        self.bag = bag
        self.wanted = [t if t.startswith("/") else "/" + t for t in topics]
        self.record_all = record_all
        self.exclude = exclude
        self.depth = depth
        self.subs: dict[str, _Sub] = {}
        self.writer = _WriterThread(bag)
        self.stop = stop_event()
        self._group = _DrainedHere()
        self.warned: set[str] = set()
        self._wait_set: Any = None
        self.elapsed = 0.0

    # discovery ---------------------------------------------------------------------------
    def discover(self) -> bool:
        """Subscribe to wanted topics that now have publishers; True if anything changed."""
        changed = False
        for name, types in self.node.get_topic_names_and_types():
            if name in self.subs:
                s = self.subs[name]
                n = self.node.count_publishers(name)
                if n != s.publishers:
                    s.publishers, s.last_seq = n, None
                continue
            if not (self.record_all or name in self.wanted):
                continue
            if self.exclude is not None and self.exclude.search(name):
                continue
            if self._subscribe(name, types):
                changed = True
        return changed

    def _subscribe(self, name: str, types: list[str]) -> bool:
        infos = self.node.get_publishers_info_by_topic(name)
        if not infos:
            return False  # only subscribers so far; nothing to record
        type_name = infos[0].topic_type
        if len({i.topic_type for i in infos}) > 1 and name not in self.warned:
            self.warned.add(name)
            log(f"warning: {name} has publishers of several types; recording {type_name}")
        try:
            msg_type = import_message_class(type_name)
            message_definition(type_name)
        except MsgDefError as exc:
            if name not in self.warned:
                self.warned.add(name)
                log(f"warning: not recording {name}: {exc}")
            return False
        offered = [i.qos_profile for i in infos]
        qos = subscription_qos(offered, self.depth)
        self.writer.queue.put(("topic", name, type_name, [qos_to_dict(q) for q in offered],
                               str(infos[0].topic_type_hash)))
        entry: _Sub | None = None

        def on_lost(event: Any) -> None:
            if entry is not None:
                entry.lost_events = int(event.total_count)

        sub = self.node.create_subscription(
            msg_type, name, lambda _m: None, qos, raw=True, callback_group=self._group,
            event_callbacks=SubscriptionEventCallbacks(message_lost=on_lost))
        entry = _Sub(name, type_name, sub, msg_type, len(infos))
        self.subs[name] = entry
        log(f"subscribed {name} [{type_name}] reliability={qos.reliability.name.lower()} "
            f"durability={qos.durability.name.lower()}")
        return True

    # draining ------------------------------------------------------------------------------
    def _build_wait_set(self) -> None:
        n_events = sum(len(s.sub.event_handlers) for s in self.subs.values())
        self._wait_set = _rclpy.WaitSet(len(self.subs), 0, 0, 0, 0, n_events,
                                        self.node.context.handle)

    def spin_once(self, timeout_s: float) -> int:
        """Wait for data, take everything queued, queue it for writing; returns count taken."""
        ws = self._wait_set
        ws.clear_entities()
        for s in self.subs.values():
            ws.add_subscription(s.sub.handle)
            for h in s.sub.event_handlers:
                h.add_to_wait_set(ws)
        ws.wait(int(timeout_s * 1e9))
        ready = set(ws.get_ready_entities("subscription"))
        for s in self.subs.values():
            for h in s.sub.event_handlers:
                if h.is_ready(ws):
                    data = h.take_data()
                    if data is not None:
                        h.callback(data)
        return self.drain([s for s in self.subs.values() if s.sub.handle.pointer in ready])

    def drain(self, subs: list[_Sub]) -> int:
        batch: list[tuple[str, bytes, int, int, int]] = []
        for s in subs:
            take = s.sub.handle.take_message
            msg_type = s.msg_type
            topic = s.topic
            single = s.publishers == 1
            for _ in range(_MAX_BATCH):
                r = take(msg_type, True)
                if r is None:
                    break
                data, info = r
                seq = info.get("publication_sequence_number") or 0
                if single and seq:
                    if s.last_seq is not None and seq > s.last_seq + 1:
                        s.seq_gaps += seq - s.last_seq - 1
                    s.last_seq = seq
                log_t = info.get("received_timestamp") or time.time_ns()
                batch.append((topic, data, log_t, info.get("source_timestamp") or log_t, seq))
        if batch:
            counts: dict[str, int] = {}
            for m in batch:
                counts[m[0]] = counts.get(m[0], 0) + 1
            for t, n in counts.items():
                self.subs[t].received += n
            self.writer.queue.put(("msgs", batch))
        return len(batch)

    def run(self, status_interval: float, discovery_interval: float,
            max_duration: float | None) -> None:
        """Record until the stop event (a signal), `max_duration` or a writer error; on every
        exit path the writer thread writes what was taken and closes the bag."""
        self.writer.start()
        t0 = time.monotonic()
        try:
            self._loop(t0, status_interval, discovery_interval, max_duration)
            # Whatever arrived before the stop request is recorded too (bounded: a topic
            # that keeps flooding must not hold the shutdown).
            deadline = time.monotonic() + 1.0
            while self.subs and self.drain(list(self.subs.values())) and \
                    time.monotonic() < deadline:
                pass
        finally:
            self.writer.queue.put(("stop",))
            self.writer.join()
            self.elapsed = time.monotonic() - t0

    def _loop(self, t0: float, status_interval: float, discovery_interval: float,
              max_duration: float | None) -> None:
        self.discover()
        self._build_wait_set()
        next_discovery = t0 + discovery_interval
        next_status = t0 + status_interval
        last_count, last_t = 0, t0
        while not self.stop.is_set():
            if not self.subs:
                self.stop.wait(0.05)
            else:
                self.spin_once(0.05)
            now = time.monotonic()
            if now >= next_discovery:
                next_discovery = now + discovery_interval
                if (self.record_all or len(self.subs) < len(self.wanted)) and self.discover():
                    self._build_wait_set()
                elif self.subs:
                    self.discover()  # refresh publisher counts for gap accounting
            if status_interval > 0 and now >= next_status:
                total = self.received
                rate = (total - last_count) / max(now - last_t, 1e-9)
                status(f"recording {self.bag.path.name}: {total} msgs, {rate:.0f} msg/s, "
                       f"{self.drops} dropped, {len(self.subs)} topics")
                last_count, last_t, next_status = total, now, now + status_interval
            if self.writer.error is not None or not self.node.context.ok():
                break
            if max_duration is not None and now - t0 >= max_duration:
                break

    @property
    def received(self) -> int:
        return sum(s.received for s in self.subs.values())

    @property
    def drops(self) -> int:
        return sum(s.drops for s in self.subs.values())


_status_tty = sys.stderr.isatty()


def log(text: str) -> None:
    """Progress to stderr, so stdout keeps only the summary."""
    sys.stderr.write(("\n" if _status_tty else "") + text + "\n")
    sys.stderr.flush()


def status(text: str) -> None:
    """One live status line: rewritten in place on a terminal, one line per update otherwise."""
    sys.stderr.write(f"\r\x1b[K{text}" if _status_tty else text + "\n")
    sys.stderr.flush()


def _parser(prog: str = "record") -> argparse.ArgumentParser:
    p = ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    p.add_argument("topics", nargs="*", help="topics to record")
    p.add_argument("-o", "--output", help="bag directory to create (default rosbag2_<time>)")
    p.add_argument("-a", "--all", action="store_true",
                   help="record every topic, including ones that appear later")
    p.add_argument("-x", "--exclude", type=regex,
                   help="regex (re.search) of topics not to record")
    p.add_argument("--compression", choices=sorted(COMPRESSIONS), default="zstd",
                   help="MCAP chunk compression (default zstd)")
    p.add_argument("--chunk-size", type=number(int, 1, MAX_CHUNK_BYTES // 4), default=1 << 20,
                   help="uncompressed bytes per MCAP chunk (default 1 MiB)")
    p.add_argument("--chunk-interval", type=number(float, 0, 3600, lo_open=True), default=1.0,
                   help="close a chunk after this many seconds, bounding what a crash loses")
    p.add_argument("--qos-depth", type=number(int, 1, 1_000_000), default=10000,
                   help="subscription queue depth (keep-last), absorbs bursts (default 10000)")
    p.add_argument("--status-interval", type=number(float, 0, 3600), default=1.0,
                   help="seconds between status lines, 0 for none")
    p.add_argument("--discovery-interval", type=number(float, 0.01, 60), default=0.2,
                   help="seconds between topic discovery polls")
    p.add_argument("--max-duration", type=number(float, 0, lo_open=True),
                   help="stop after this many seconds")
    return p


def parse_args(argv: list[str], prog: str = "record") -> argparse.Namespace:
    """Our arguments; a bad one is one line and exit 2, before anything starts."""
    p = _parser(prog)
    args = p.parse_args(argv)
    if not args.topics and not args.all:
        p.error("give topics to record or --all")
    return args


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv if argv is None else argv
    prog = command_name(argv[0] if argv else "", "record")
    ours, ros_argv = split_ros_args(argv)
    args = parse_args(ours, prog)  # --help prints and exits 0 here, before any bag or node exists
    out = Path(args.output or time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S"))
    try:
        bag = BagWriter(out, compression=args.compression, chunk_bytes=args.chunk_size,
                        chunk_interval_s=args.chunk_interval)
    except (OSError, ValueError) as exc:
        print(f"{prog}: error: cannot create bag {out}: {exc}", file=sys.stderr)
        return 2
    rec: Recorder | None = None

    def make_node() -> Node:
        nonlocal rec
        node = Node("wow_orin_recorder")
        NO_PARAMETERS.declare_all(node)
        rec = Recorder(node, bag, args.topics, args.all, args.exclude, args.qos_depth)
        return node

    def work(_node: Node, _stop: threading.Event) -> None:
        log(f"recording to {out}/{bag.file_name}")
        assert rec is not None  # run_node calls make_node before work
        rec.run(args.status_interval, args.discovery_interval, args.max_duration)

    try:
        code = run_node(prog, make_node, ros_argv, usage=_parser(prog).format_help(), work=work)
    finally:
        if rec is None or rec.writer.ident is None:
            bag.close()  # stopped before recording began: still a complete (empty) bag
    if code or rec is None or rec.writer.ident is None:
        return code
    if _status_tty:
        sys.stderr.write("\n")
    if rec.writer.error is not None:
        print(f"{prog}: error while writing {out}: {rec.writer.error}", file=sys.stderr)
        return 1
    size = (out / bag.file_name).stat().st_size
    rate = rec.received / max(rec.elapsed, 1e-9)
    print(f"Recorded {out}: {rec.received} messages on {len(rec.subs)} topics in "
          f"{rec.elapsed:.2f} s ({rate:.0f} msg/s), {rec.drops} dropped, {size / 1024:.1f} KiB")
    for s in rec.subs.values():
        print(f"  {s.topic}  {s.type}  {s.received} msgs  {s.drops} dropped")
    return 0


if __name__ == "__main__":
    sys.exit(main())
