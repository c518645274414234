"""`wow-orin-bag play NAME` (= `ros2 run wow_orin_bag replay NAME`): publish a bag with its timing.

Messages are published as the recorded CDR bytes (never deserialized), on a schedule taken
from their log times: `--rate` scales it, `--start`/`--duration` cut a window, `--loop`
repeats, `--topics` and `--exclude REGEX` select topics. `--clock` publishes the bag time on
/clock for nodes with use_sim_time, and then the recorded /clock is not played (two clocks on
one topic jump back and forth: one clock per domain). Timing
arguments must be finite and in range (one line, exit 2). The process runs on
wow_orin_runtime.lifecycle: SIGINT or SIGTERM stops playback and exits 0.
"""

from __future__ import annotations

import argparse
import itertools
import queue
import sys
import threading
import time
from collections.abc import Iterator
from typing import Any

from rclpy.exceptions import InvalidTopicNameException
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile
from rclpy.validate_full_topic_name import validate_full_topic_name

from wow_orin_runtime.argtypes import ArgumentParser, number, regex, short
from wow_orin_runtime.lifecycle import ParameterError, run_node, stop_event

from .bag_reader import Bag, BagError, BagMessage
from .msgdefs import MsgDefError, import_message_class
from .qos import publisher_qos
from .rosargs import NO_PARAMETERS, command_name, split_ros_args

_stop = stop_event()  # set by SIGINT/SIGTERM (lifecycle) or when playback is over


def sleep_until(t: float) -> bool:
    """Sleep to monotonic time t, the last 0.2 ms spinning (sleep overshoot is ~0.1 ms);
    False if a stop was requested."""
    while not _stop.is_set():
        d = t - time.monotonic()
        if d <= 0:
            return True
        if d > 0.0004:
            time.sleep(min(d - 0.0002, 0.1))
    return False


def _topic(name: str, what: str) -> str:
    """A full topic name, or ParameterError naming `what` (a bag's topic, a remap target)."""
    try:
        validate_full_topic_name(name)
    except InvalidTopicNameException:
        raise ParameterError(f"{what} {short(name)} is not a valid ROS topic name") from None
    return name


def parse_remaps(items: list[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in items:
        if ":=" not in item:
            raise ParameterError(f"bad remapping {short(item)}: expected FROM:=TO")
        src, dst = item.split(":=", 1)
        out["/" + src.lstrip("/")] = _topic("/" + dst.lstrip("/"), "--remap target")
    return out


def _parser(prog: str = "replay") -> argparse.ArgumentParser:
    p = ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    p.add_argument("bag", help="bag directory, or a .mcap/.db3 file")
    p.add_argument("-r", "--rate", type=number(float, 1e-3, 1e3), default=1.0,
                   help="playback speed factor (0.001 to 1000)")
    p.add_argument("--start", type=number(float, 0, 1e9), default=0.0,
                   help="start this many seconds after the bag's first message")
    p.add_argument("--duration", type=number(float, 0, 1e9, lo_open=True),
                   help="play only this many seconds of the bag")
    p.add_argument("-l", "--loop", action="store_true", help="repeat until interrupted")
    p.add_argument("--topics", nargs="+", help="replay only these topics")
    p.add_argument("-x", "--exclude", type=regex, metavar="REGEX",
                   help="do not replay topics matching this regex (re.search, as record's --exclude)")
    p.add_argument("--remap", nargs="+", default=[], metavar="FROM:=TO",
                   help="publish topic FROM as TO")
    p.add_argument("--clock", type=number(float, 0, 1e4), nargs="?", const=40.0, default=0.0,
                   metavar="HZ", help="publish bag time on /clock at HZ (default 40 when given)")
    p.add_argument("--delay", type=number(float, 0, 3600), default=0.0,
                   help="seconds to wait after creating publishers (discovery) before playing")
    p.add_argument("--wait-for-subscribers", type=number(int, 0, 1000), default=0, metavar="N",
                   help="before playing, wait (up to 10 s) until every topic has N subscribers")
    p.add_argument("--recover", action="store_true",
                   help="play the completed chunks of a truncated (killed) recording")
    return p


def parse_args(argv: list[str], prog: str = "replay") -> argparse.Namespace:
    """Our arguments; a bad one is one line and exit 2, before anything starts."""
    return _parser(prog).parse_args(argv)


class Player:
    """Publishers for the selected topics and the timed publish loop."""

    def __init__(self, node: Node, bag: Bag, args: argparse.Namespace, prog: str = "replay") -> None:
        self.node, self.bag, self.args = node, bag, args
        info = bag.info()
        self.info = info
        remaps = parse_remaps(args.remap)
        names = set(info.topics)
        if args.topics:
            wanted = {"/" + t.lstrip("/") for t in args.topics}
            unknown = wanted - names
            if unknown:
                raise BagError(f"topics not in the bag: {short(sorted(unknown))}")
            names = wanted
        if args.exclude is not None:
            names = {n for n in names if not args.exclude.search(n)}
        if args.clock > 0 and "/clock" in names:
            names.discard("/clock")
            print(f"{prog}: note: --clock publishes the bag time on /clock: the recorded /clock is "
                  "not played", file=sys.stderr)
        self.publishers: dict[str, Any] = {}
        for name in sorted(names):
            t = info.topics[name]
            try:
                _topic(name, "topic")
                cls = import_message_class(t.type)
            except (MsgDefError, ParameterError) as exc:
                print(f"{prog}: warning: skipping {short(name)}: {exc}", file=sys.stderr)
                continue
            self.publishers[name] = node.create_publisher(
                cls, remaps.get(name, name), publisher_qos(t.qos))
        if not self.publishers:
            raise BagError(f"{bag.path}: nothing to replay (no playable topics selected)")
        self.clock_pub: Publisher | None = None
        if args.clock > 0:
            from rosgraph_msgs.msg import Clock

            self.clock_pub = node.create_publisher(Clock, "/clock", QoSProfile(depth=10))
            self._clock_cls = Clock
        self.published = 0

    def wait_ready(self) -> None:
        n = self.args.wait_for_subscribers
        deadline = time.monotonic() + 10.0
        while n and not _stop.is_set() and time.monotonic() < deadline and any(
                p.get_subscription_count() < n for p in self.publishers.values()):
            time.sleep(0.01)
        if self.args.delay > 0:
            sleep_until(time.monotonic() + self.args.delay)

    def _window(self) -> tuple[int, int | None]:
        start = self.info.start_ns + int(self.args.start * 1e9)
        end = start + int(self.args.duration * 1e9) if self.args.duration is not None else None
        return start, end

    def _messages(self) -> Iterator[BagMessage]:
        """Bag messages read ahead by a thread, so chunk reads and decompression never delay
        a publish; reader errors are re-raised here."""
        start, end = self._window()
        q: queue.Queue[BagMessage | BaseException | None] = queue.Queue(maxsize=20000)

        def read() -> None:
            try:
                for m in self.bag.messages(self.publishers.keys(), start, end):
                    while not _stop.is_set():
                        try:
                            q.put(m, timeout=0.1)
                            break
                        except queue.Full:
                            continue
                    if _stop.is_set():
                        return
                q.put(None)
            except BaseException as exc:  # noqa: BLE001 - handed to the playing thread
                q.put(exc)

        threading.Thread(target=read, name="bag-reader", daemon=True).start()
        while True:
            try:
                item = q.get(timeout=0.1)
            except queue.Empty:
                if _stop.is_set():
                    return
                continue
            if item is None:
                return
            if isinstance(item, BaseException):
                raise item
            yield item

    def _publish_clock(self, clock_pub: Publisher, bag_ns: int) -> None:
        msg = self._clock_cls()
        msg.clock.sec, msg.clock.nanosec = divmod(bag_ns, 1_000_000_000)
        clock_pub.publish(msg)

    def play_once(self) -> None:
        rate = self.args.rate
        base, _ = self._window()
        clock_period = 1.0 / self.args.clock if self.clock_pub else 0.0
        pubs = self.publishers
        messages = self._messages()
        first = next(messages, None)  # the first chunk is read before the clock starts
        if first is None:
            return
        t0 = next_clock = time.monotonic()
        for m in itertools.chain([first], messages):
            due = t0 + (m.log_time - base) / 1e9 / rate
            while self.clock_pub is not None and next_clock <= due:
                if not sleep_until(next_clock):
                    return
                self._publish_clock(self.clock_pub, base + int((next_clock - t0) * rate * 1e9))
                next_clock += clock_period
            if not sleep_until(due):
                return
            pubs[m.topic].publish(m.data)
            self.published += 1
        if self.clock_pub is not None and not _stop.is_set():
            self._publish_clock(self.clock_pub, base + int((time.monotonic() - t0) * rate * 1e9))


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv if argv is None else argv
    prog = command_name(argv[0] if argv else "", "replay")
    ours, ros_argv = split_ros_args(argv)
    args = parse_args(ours, prog)  # --help prints and exits 0 here, before anything starts
    try:
        parse_remaps(args.remap)
        bag = Bag(args.bag, recover=args.recover)
    except (BagError, ParameterError, OSError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2

    def work(node: Node, stop: threading.Event) -> None:
        t_start = time.monotonic()
        player = Player(node, bag, args, prog)
        player.wait_ready()
        print(f"playing {bag.path}: {len(player.publishers)} topics", file=sys.stderr, flush=True)
        while not stop.is_set():
            before = player.published
            player.play_once()
            if not args.loop:
                break
            if player.published == before and not stop.is_set():  # else: a busy empty loop
                raise BagError(f"{bag.path}: no messages in the selected window: nothing to loop")
        print(f"Replayed {player.published} messages from {bag.path} "
              f"in {time.monotonic() - t_start:.2f} s")
        time.sleep(0.1)  # let reliable writers hand the last samples to the readers

    def make_node() -> Node:
        node = Node("wow_orin_player")
        NO_PARAMETERS.declare_all(node)
        return node

    return run_node(prog, make_node, ros_argv,
                    usage=_parser(prog).format_help(), work=work, errors=(BagError, ParameterError))


if __name__ == "__main__":
    sys.exit(main())
