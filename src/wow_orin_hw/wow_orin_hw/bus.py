"""Polling the motors of one bus, and of several buses in parallel (one thread each).

An A1 line is strict request/reply, so the motors of one bus are polled in turn; buses are
independent, so each gets its own thread and a 9-motor cycle costs one bus's wire time
(3 × 233 µs at 4.8 Mbaud). Each exchange is classified (ok, timeout, short, CRC, header,
id mismatch), counted per motor and retried `retries` times within the cycle; the
safety layer decides what repeated failures mean.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from wow_orin_hw.a1_protocol import (
    FEEDBACK_SIZE,
    HEADER,
    A1ProtocolError,
    CommandEncoder,
    CrcError,
    FeedbackChecker,
    HeaderError,
    MotorCommand,
    MotorFeedback,
    PacketLengthError,
    feedback_from_checked,
)
from wow_orin_hw.config import BusConfig
from wow_orin_hw.transport import Transport, TransportError, can_exchange_buses, exchange_buses

try:  # C encoder (same bytes as CommandEncoder; None for invalid values, which Python reports)
    from wow_orin_hw._a1_exchange import encode as _c_encode
except ImportError:  # pragma: no cover - only without a C compiler at build time
    _c_encode = None

OK = "ok"
TIMEOUT = "timeout"
SHORT = "short_packet"
CRC = "crc_error"
HEADER_ERR = "header_error"
ID_MISMATCH = "id_mismatch"
IO_ERROR = "io_error"


@dataclass(slots=True)
class MotorStats:
    """Counters of one motor since start; `consecutive_failures` counts whole cycles in
    which every attempt failed (what the safety layer watches)."""

    exchanges: int = 0
    ok: int = 0
    timeouts: int = 0
    short_packets: int = 0
    crc_errors: int = 0
    header_errors: int = 0
    id_mismatches: int = 0
    io_errors: int = 0
    stray_replies: int = 0  # valid replies from another id (a late reply), skipped
    retries: int = 0
    consecutive_failures: int = 0
    last_outcome: str = OK
    last_error: str = ""

    def count(self, outcome: str) -> None:
        if outcome == TIMEOUT:
            self.timeouts += 1
        elif outcome == SHORT:
            self.short_packets += 1
        elif outcome == CRC:
            self.crc_errors += 1
        elif outcome == HEADER_ERR:
            self.header_errors += 1
        elif outcome == ID_MISMATCH:
            self.id_mismatches += 1
        elif outcome == IO_ERROR:
            self.io_errors += 1


@dataclass
class BusWorker:
    """The motors of one bus and their counters; `poll` runs one cycle on the caller's
    thread, `BusSet` runs it on the bus's own thread.

    Hot path (a good reply, the usual case): one write, one poll, one readv into a
    preallocated buffer, an in-place CRC check, one MotorFeedback built; no logging, no
    string formatting, plain counters. Anything else (timeout, short, garbage, CRC, stray
    reply) goes through the general path with the bytes already read pushed back, so it is
    classified exactly as before.
    """

    config: BusConfig
    transport: Transport
    stats: dict[int, MotorStats] = field(default_factory=dict)
    cpu_s: float = 0.0  # thread CPU time of the last poll (driver's own time, no waiting)
    thread_cpu_s: float = 0.0  # the bus thread's whole CPU per cycle (BusSet, parallel)
    _packed: dict[int, tuple[MotorCommand, bytes]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for m in self.config.motors:
            self.stats.setdefault(m.id, MotorStats())
        self._reply = bytearray(FEEDBACK_SIZE)
        self._checker = FeedbackChecker()
        self._encoder = CommandEncoder()
        self._last_values: dict[int, tuple[int, float, float, float, float, float]] = {}
        self._packets: dict[int, bytes] = {}
        self._batch_replies = bytearray(FEEDBACK_SIZE * len(self.config.motors))  # C replies

    def poll(self, commands: dict[int, MotorCommand]) -> dict[int, MotorFeedback | None]:
        t0 = time.thread_time()
        out = {mid: self.exchange(cmd) for mid, cmd in commands.items()}
        self.cpu_s = time.thread_time() - t0
        return out

    def poll_values(self, motor_ids: list[int], values: list[tuple[int, float, float, float,
                                                                      float, float]]
                    ) -> list[MotorFeedback | None]:
        """`poll` without MotorCommand objects: per motor (mode, tau, dq, q, kp, kd) in
        protocol units; a motor whose values did not change reuses its last packet.

        Where the transport has a batch path (`exchange_batch`, the C exchange on a tty)
        the good replies of the whole bus come back from one call; the first motor whose
        reply is not good continues in Python exactly as after `exchange_into`."""
        t0 = time.thread_time()
        row = self.packets_for(motor_ids, values)
        out: list[MotorFeedback | None] = []
        self.poll_from(motor_ids, row, 0, out)
        self.cpu_s = time.thread_time() - t0
        return out

    def packets_for(self, motor_ids: list[int], values: list[tuple[int, float, float, float,
                                                                      float, float]]) -> list[bytes]:
        """The encoded command of each motor (reusing last cycle's packet if unchanged)."""
        last, packets, c_encode = self._last_values, self._packets, _c_encode
        row = []
        for mid, v in zip(motor_ids, values, strict=True):
            packet = packets.get(mid)
            if packet is None or last.get(mid) != v:
                packet = c_encode(mid, *v) if c_encode is not None else None
                if packet is None:
                    packet = bytes(self._encoder.encode(mid, *v))
                packets[mid] = packet
                last[mid] = v
            row.append(packet)
        return row

    def poll_from(self, motor_ids: list[int], row: list[bytes], k: int,
                  out: list[MotorFeedback | None]) -> None:
        """Exchange motors k.. of the bus, appending their feedback to `out`."""
        n = len(motor_ids)
        while k < n:
            batch = self.transport.exchange_batch(b"".join(row[k:]), bytes(motor_ids[k:]),
                                                  self._batch_replies, self.config.reply_timeout_s)
            if batch is None:  # no batch path (CAN, pushed-back bytes): one by one
                out.append(self._exchange(motor_ids[k], row[k]))
                k += 1
            else:
                k = self.take_batch(motor_ids, row, k, *batch, out)

    def take_batch(self, motor_ids: list[int], row: list[bytes], k: int, done: int, nread: int,
                   error: str, out: list[MotorFeedback | None]) -> int:
        """Book a batch exchange of motors k..: `done` good replies in `_batch_replies`,
        then (if any is left) the failed first attempt of the next motor, classified and
        retried in Python. Returns the index of the next motor still to exchange."""
        replies = self._batch_replies
        for j in range(done):
            st = self.stats[motor_ids[k + j]]
            st.exchanges += 1
            self._ok(st)
            out.append(feedback_from_checked(replies, j * FEEDBACK_SIZE))
        k += done
        if k >= len(motor_ids):
            return k
        st = self.stats[motor_ids[k]]
        st.exchanges += 1
        if error:
            out.append(self._first_attempt_failed(st, motor_ids[k], row[k], IO_ERROR, error))
        else:
            # A timeout already waited the whole reply timeout in C; a partial or bad reply
            # gets the usual wait for the rest.
            got = bytes(replies[done * FEEDBACK_SIZE:done * FEEDBACK_SIZE + nread])
            wait = self.config.reply_timeout_s if nread else 0.0
            out.append(self._after_first_attempt(st, motor_ids[k], row[k], got,
                                                 time.monotonic() + wait))
        return k + 1

    def exchange(self, cmd: MotorCommand) -> MotorFeedback | None:
        """Send one command, return its validated reply or None after all retries."""
        last = self._packed.get(cmd.motor_id)
        if last is not None and last[0] == cmd:
            packet = last[1]  # same command as last cycle (policy runs slower than the loop)
        else:
            packet = cmd.pack()
            self._packed[cmd.motor_id] = (cmd, packet)
        return self._exchange(cmd.motor_id, packet)

    def _exchange(self, motor_id: int, packet: bytes) -> MotorFeedback | None:
        st = self.stats[motor_id]
        st.exchanges += 1
        tr = self.transport
        timeout = self.config.reply_timeout_s
        # Attempt 0, fast path.
        start = time.monotonic()
        try:
            n = tr.exchange_into(packet, self._reply, timeout)
        except TransportError as e:
            return self._first_attempt_failed(st, motor_id, packet, IO_ERROR, str(e))
        reply = self._reply
        if (n == FEEDBACK_SIZE and reply[0] == 0xFE and reply[1] == 0xEE
                and reply[2] == motor_id and self._checker.crc_ok(reply)):
            st.ok += 1
            if st.consecutive_failures:
                st.consecutive_failures = 0
            if st.last_outcome is not OK:
                st.last_outcome = OK
            return feedback_from_checked(reply)
        if n < 0:  # no fast path on this transport (CAN): the general one
            return self._exchange_general(st, motor_id, packet, timeout, 0)
        return self._after_first_attempt(st, motor_id, packet, bytes(reply[:n]), start + timeout)

    def _after_first_attempt(self, st: MotorStats, motor_id: int, packet: bytes, got: bytes,
                             deadline: float) -> MotorFeedback | None:
        """The first attempt did not read a good reply (`got`: what it read, maybe nothing):
        classify it with the general receive (which waits for the rest until `deadline`),
        then retry."""
        if got:
            self.transport.unread(got)
        try:
            fb, outcome, detail = self._receive(motor_id, deadline, st)
        except TransportError as e:
            fb, outcome, detail = None, IO_ERROR, str(e)
        if fb is not None:
            self._ok(st)
            return fb
        return self._first_attempt_failed(st, motor_id, packet, outcome, detail)

    def _first_attempt_failed(self, st: MotorStats, motor_id: int, packet: bytes, outcome: str,
                              detail: str) -> MotorFeedback | None:
        self._failed(st, outcome, detail)
        return self._exchange_general(st, motor_id, packet, self.config.reply_timeout_s, 1)

    def _ok(self, st: MotorStats) -> None:
        st.ok += 1
        st.consecutive_failures = 0
        st.last_outcome = OK

    def _failed(self, st: MotorStats, outcome: str, detail: str) -> None:
        st.count(outcome)
        st.last_outcome, st.last_error = outcome, detail
        try:
            self.transport.discard_input()
        except (OSError, ValueError):
            pass

    def _exchange_general(self, st: MotorStats, motor_id: int, packet: bytes,
                          timeout: float, first: int) -> MotorFeedback | None:
        """Attempts `first` .. `retries` with send / receive (retries, CAN)."""
        tr = self.transport
        for attempt in range(first, 1 + self.config.retries):
            if attempt:
                st.retries += 1
            try:
                tr.send(packet)
                fb, outcome, detail = self._receive(motor_id, time.monotonic() + timeout, st)
            except TransportError as e:
                fb, outcome, detail = None, IO_ERROR, str(e)
            if fb is not None:
                self._ok(st)
                return fb
            self._failed(st, outcome, detail)
        st.consecutive_failures += 1
        return None

    def _receive(self, motor_id: int, deadline: float,
                 st: MotorStats) -> tuple[MotorFeedback | None, str, str]:
        tr = self.transport
        outcome, detail = TIMEOUT, ""
        remaining = deadline - time.monotonic()
        while remaining > 0.0:
            frame = tr.receive(FEEDBACK_SIZE, remaining)
            if not frame:
                break
            try:
                fb = MotorFeedback.unpack(frame)
            except (CrcError, HeaderError) as e:
                outcome = CRC if isinstance(e, CrcError) else HEADER_ERR
                detail = str(e)
                nxt = frame.find(HEADER, 1)  # a false header in garbage: resync on the next
                if nxt > 0:
                    tr.unread(frame[nxt:])
                    remaining = deadline - time.monotonic()
                    continue
                break
            except PacketLengthError as e:
                return None, SHORT, str(e)
            except A1ProtocolError as e:
                return None, ID_MISMATCH, str(e)
            if fb.motor_id == motor_id:
                return fb, OK, ""
            st.stray_replies += 1
            outcome, detail = ID_MISMATCH, f"reply from id {fb.motor_id}, expected {motor_id}"
            remaining = deadline - time.monotonic()
        if outcome == TIMEOUT:
            detail = f"no reply within {self.config.reply_timeout_s * 1e3:.1f} ms"
        return None, outcome, detail


class BusSet:
    """Several buses polled in parallel: one thread per bus (`polling="threads"`), or all
    tty buses from the calling thread with one poll() (`"single_thread"`, the C
    `exchange_buses`; the wire timing is the same, the thread hand-offs are gone).

    The hand-off uses bare locks as binary semaphores (cheaper than Events: this runs at
    the control rate). A bus whose thread has not finished within the cycle budget (a
    hung driver) is reported as missing and skipped until it finishes.

    A cycle without bus i's result in time counts as a failed one for each of its motors
    (`failed_cycles`): they got no command and were not heard, so a bus that hangs for good
    trips the safety like a silent motor. The poll still out counts once (`_busy`), each
    cycle it blocks counts once more (`_unpolled`); when the bus is back in time, a motor
    that still fails carries the skipped cycles on (its count never drops mid-fault).
    """

    def __init__(self, workers: list[BusWorker], parallel: bool = True,
                 polling: str = "threads") -> None:
        self.workers = workers
        self.single_thread = (parallel and polling == "single_thread"
                              and can_exchange_buses([w.transport for w in workers]))
        self.parallel = parallel and len(workers) > 1 and not self.single_thread
        self._jobs: list[tuple[Callable[..., Any], tuple[Any, ...]]] = [
            (dict, ()) for _ in workers]
        self._results: list[Any] = [None for _ in workers]
        self._busy = [False] * len(workers)
        self._unpolled = [0] * len(workers)
        self._stop = False
        self._go = [threading.Lock() for _ in workers]
        self._done = [threading.Lock() for _ in workers]
        self._threads: list[threading.Thread] = []
        self._budget = self.budget_s()
        if self.parallel:
            for i, w in enumerate(workers):
                self._go[i].acquire()
                self._done[i].acquire()
                t = threading.Thread(target=self._run, args=(i,), daemon=True,
                                     name=f"a1-bus-{w.config.name}")
                t.start()
                self._threads.append(t)

    def budget_s(self) -> float:
        """Longest a cycle may take: every motor timing out on every attempt, plus slack."""
        return max(len(w.config.motors) * (1 + w.config.retries) * w.config.reply_timeout_s
                   for w in self.workers) + 0.05

    def _run(self, i: int) -> None:
        w = self.workers[i]
        go, done = self._go[i], self._done[i]
        clock = time.thread_time
        t_prev = clock()
        while True:
            go.acquire()
            if self._stop:
                return
            fn, args = self._jobs[i]
            try:
                self._results[i] = fn(*args)
            except Exception as e:  # noqa: BLE001 - a bus thread must never die silently
                self._results[i] = None
                for st in w.stats.values():  # a failed cycle for every motor: safety sees it
                    st.consecutive_failures += 1
                    st.last_error = f"bus thread error: {type(e).__name__}: {str(e)[:80]}"
            now = clock()
            w.thread_cpu_s = now - t_prev  # everything since the last cycle, wake-up included
            t_prev = now
            done.release()

    def _dispatch(self, jobs: list[tuple[Callable[..., Any], tuple[Any, ...]]]) -> list[Any]:
        """Run one job per bus (in parallel); None for a bus that failed or is still busy."""
        if not self.parallel:
            return [fn(*args) for fn, args in jobs]
        busy, go, done = self._busy, self._go, self._done
        started = [False] * len(jobs)
        for i, job in enumerate(jobs):
            if busy[i]:
                continue
            self._jobs[i] = job
            go[i].release()
            started[i] = True
        results: list[Any] = [None] * len(jobs)
        for i in range(len(jobs)):
            if busy[i] and done[i].acquire(blocking=False):
                busy[i] = False  # finished late: usable again next cycle
            if not started[i]:
                continue
            if done[i].acquire(timeout=self._budget):
                results[i] = self._results[i]
            else:
                busy[i] = True
        for i in range(len(jobs)):
            if not started[i]:
                self._unpolled[i] += 1
            elif not busy[i] and self._unpolled[i]:  # back in time: fold the skipped cycles in
                for st in self.workers[i].stats.values():
                    if st.consecutive_failures:
                        st.consecutive_failures += self._unpolled[i]
                self._unpolled[i] = 0
        return results

    def missed(self, bus_index: int) -> int:
        """Cycles bus `bus_index` has gone without a result in time (0: it answers)."""
        return self._unpolled[bus_index] + self._busy[bus_index]

    def failed_cycles(self, bus_index: int, motor_id: int) -> int:
        """Cycles in a row the motor was not heard: its own failed exchanges, plus the
        cycles its bus has missed since (the safety layer's count)."""
        return self.workers[bus_index].stats[motor_id].consecutive_failures + self.missed(bus_index)

    def cycle(self, commands: list[dict[int, MotorCommand]]
              ) -> list[dict[int, MotorFeedback | None]]:
        """Poll every bus once; per bus a dict motor id -> feedback (None: failed)."""
        res = self._dispatch([(w.poll, (c,)) for w, c in zip(self.workers, commands,
                                                             strict=True)])
        return [r if r is not None else dict.fromkeys(c) for r, c in zip(res, commands,
                                                                          strict=True)]

    def cycle_values(self, motor_ids: list[list[int]],
                     values: list[list[tuple[int, float, float, float, float, float]]]
                     ) -> list[list[MotorFeedback | None]]:
        """`cycle` in the hot-path form (`BusWorker.poll_values`): per bus a list of
        feedback in the order of its motor ids (None: failed)."""
        if self.single_thread:
            return self._cycle_single_thread(motor_ids, values)
        res = self._dispatch([(w.poll_values, (m, v)) for w, m, v in
                              zip(self.workers, motor_ids, values, strict=True)])
        return [r if r is not None else [None] * len(m) for r, m in zip(res, motor_ids,
                                                                        strict=True)]

    def _cycle_single_thread(self, motor_ids: list[list[int]],
                             values: list[list[tuple[int, float, float, float, float, float]]]
                             ) -> list[list[MotorFeedback | None]]:
        workers = self.workers
        rows = [w.packets_for(m, v) for w, m, v in zip(workers, motor_ids, values, strict=True)]
        res = exchange_buses([w.transport for w in workers], [b"".join(r) for r in rows],
                             [bytes(m) for m in motor_ids], [w._batch_replies for w in workers],
                             [w.config.reply_timeout_s for w in workers])
        out: list[list[MotorFeedback | None]] = []
        for i, (w, m, r) in enumerate(zip(workers, motor_ids, rows, strict=True)):
            o: list[MotorFeedback | None] = []
            k = 0 if res is None else w.take_batch(m, r, 0, *res[i], o)
            w.poll_from(m, r, k, o)  # after a failure (or without the C path): in turn
            out.append(o)
        return out

    def close(self) -> None:
        self._stop = True
        for i in range(len(self._threads)):
            if not self._busy[i]:
                self._go[i].release()
        for t in self._threads:
            t.join(timeout=1.0)
        for w in self.workers:
            try:
                w.transport.close()
            except (OSError, ValueError):
                pass
