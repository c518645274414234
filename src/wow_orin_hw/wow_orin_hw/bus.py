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
from dataclasses import dataclass, field

from wow_orin_hw.a1_protocol import (
    FEEDBACK_SIZE,
    HEADER,
    A1ProtocolError,
    CrcError,
    HeaderError,
    MotorCommand,
    MotorFeedback,
    PacketLengthError,
)
from wow_orin_hw.config import BusConfig
from wow_orin_hw.transport import Transport, TransportError

OK = "ok"
TIMEOUT = "timeout"
SHORT = "short_packet"
CRC = "crc_error"
HEADER_ERR = "header_error"
ID_MISMATCH = "id_mismatch"
IO_ERROR = "io_error"
FAILURES = (TIMEOUT, SHORT, CRC, HEADER_ERR, ID_MISMATCH, IO_ERROR)


@dataclass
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
    thread, `BusSet` runs it on the bus's own thread."""

    config: BusConfig
    transport: Transport
    stats: dict[int, MotorStats] = field(default_factory=dict)
    cpu_s: float = 0.0  # thread CPU time of the last poll (driver's own time, no waiting)
    _packed: dict[int, tuple[MotorCommand, bytes]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for m in self.config.motors:
            self.stats.setdefault(m.id, MotorStats())

    def poll(self, commands: dict[int, MotorCommand]) -> dict[int, MotorFeedback | None]:
        t0 = time.thread_time()
        out = {mid: self.exchange(cmd) for mid, cmd in commands.items()}
        self.cpu_s = time.thread_time() - t0
        return out

    def exchange(self, cmd: MotorCommand) -> MotorFeedback | None:
        """Send one command, return its validated reply or None after all retries."""
        st = self.stats[cmd.motor_id]
        st.exchanges += 1
        last = self._packed.get(cmd.motor_id)
        if last is not None and last[0] == cmd:
            packet = last[1]  # same command as last cycle (policy runs slower than the loop)
        else:
            packet = cmd.pack()
            self._packed[cmd.motor_id] = (cmd, packet)
        tr = self.transport
        timeout = self.config.reply_timeout_s
        for attempt in range(1 + self.config.retries):
            if attempt:
                st.retries += 1
            try:
                tr.send(packet)
                fb, outcome, detail = self._receive(cmd.motor_id, timeout, st)
            except TransportError as e:
                fb, outcome, detail = None, IO_ERROR, str(e)
            if fb is not None:
                st.ok += 1
                st.consecutive_failures = 0
                st.last_outcome = OK
                return fb
            st.count(outcome)
            st.last_outcome, st.last_error = outcome, detail
            try:
                tr.discard_input()
            except (OSError, ValueError):
                pass
        st.consecutive_failures += 1
        return None

    def _receive(self, motor_id: int, timeout: float,
                 st: MotorStats) -> tuple[MotorFeedback | None, str, str]:
        tr = self.transport
        deadline = time.monotonic() + timeout
        outcome, detail = TIMEOUT, f"no reply within {timeout * 1e3:.1f} ms"
        remaining = timeout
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
        return None, outcome, detail


class BusSet:
    """Several buses polled in parallel, one thread per bus.

    The hand-off uses bare locks as binary semaphores (cheaper than Events: this runs at
    the control rate). A bus whose thread has not finished within the cycle budget (a
    hung driver) is reported as missing and skipped until it finishes.
    """

    def __init__(self, workers: list[BusWorker], parallel: bool = True) -> None:
        self.workers = workers
        self.parallel = parallel and len(workers) > 1
        self._commands: list[dict[int, MotorCommand]] = [{} for _ in workers]
        self._results: list[dict[int, MotorFeedback | None]] = [{} for _ in workers]
        self._busy = [False] * len(workers)
        self._stop = False
        self._go = [threading.Lock() for _ in workers]
        self._done = [threading.Lock() for _ in workers]
        self._threads: list[threading.Thread] = []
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
        while True:
            self._go[i].acquire()
            if self._stop:
                return
            try:
                self._results[i] = w.poll(self._commands[i])
            except Exception as e:  # noqa: BLE001 - a bus thread must never die silently
                self._results[i] = dict.fromkeys(self._commands[i])
                for mid in self._commands[i]:
                    w.stats[mid].last_error = f"bus thread error: {e!r}"
            self._done[i].release()

    def cycle(self, commands: list[dict[int, MotorCommand]]
              ) -> list[dict[int, MotorFeedback | None]]:
        """Poll every bus once; per bus a dict motor id -> feedback (None: failed)."""
        if not self.parallel:
            return [w.poll(c) for w, c in zip(self.workers, commands, strict=True)]
        started = []
        for i, c in enumerate(commands):
            if self._busy[i]:
                continue
            self._commands[i] = c
            self._go[i].release()
            started.append(i)
        out: list[dict[int, MotorFeedback | None]] = [dict.fromkeys(c) for c in commands]
        budget = self.budget_s()
        for i in range(len(commands)):
            if self._busy[i] and self._done[i].acquire(blocking=False):
                self._busy[i] = False  # finished late: usable again next cycle
            if i not in started:
                continue
            if self._done[i].acquire(timeout=budget):
                out[i] = self._results[i]
            else:
                self._busy[i] = True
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
