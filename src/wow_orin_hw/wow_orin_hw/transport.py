"""Byte transports for A1 packets behind one interface: RS-485 (pyserial) and CAN tunnels.

A transport moves whole packets: `send(packet)` and `receive(size, timeout)`, which
returns the next `size` bytes starting at a 0xFE 0xEE header (scanning past garbage, i.e.
resynchronising), fewer bytes if the line went quiet mid-packet (a short read), or b""
on timeout. Validation (CRC, id) is the bus's job; a transport only frames bytes.

CAN tunnel framing (ours; the A1 itself speaks RS-485 only, a bridge tunnels it):
standard 11-bit ids, one id per direction per bus (`tx_id` host -> bridge, `rx_id`
bridge -> host). Every frame's first data byte is `(index << 4) | (seq & 0x0F)`: `index`
the chunk number within the packet (0..15), `seq` a 4-bit packet counter that lets the
receiver drop chunks of an older packet. The rest of the frame is packet bytes:
7 per classic CAN frame (34 B command = 5 frames, 78 B reply = 12 frames), 63 per CAN-FD
frame (command = 1 frame padded to 48 B, reply = 2 frames of 64 and 16 B). Padding (to
a valid CAN-FD length) is zeros after the packet's last byte; the receiver knows the
packet size and ignores it. A chunk out of order or of another seq discards the packet
being assembled (counted in `framing_errors`).
"""

from __future__ import annotations

import os
import reprlib
import select
import termios
import time
from abc import ABC, abstractmethod
from typing import Any, TypeGuard

from wow_orin_hw.a1_protocol import HEADER

try:  # the C hot path (setup.py builds it; optional, the pure-Python path is equivalent)
    from wow_orin_hw._a1_exchange import exchange_buses as _c_exchange_buses
except ImportError:  # pragma: no cover - only without a C compiler at build time
    _c_exchange_buses = None

_HEAD0 = HEADER[0]
FAST_PATH = "c" if _c_exchange_buses is not None else "python"


class TransportError(OSError):
    """The port or channel cannot be opened or used."""


class Transport(ABC):
    """One physical bus (RS-485 line or CAN tunnel)."""

    garbage_bytes: int = 0  # bytes skipped while scanning for a header
    framing_errors: int = 0  # CAN chunks that did not fit the packet being assembled

    @abstractmethod
    def send(self, packet: bytes) -> None: ...

    @abstractmethod
    def receive(self, size: int, timeout: float) -> bytes: ...

    @abstractmethod
    def discard_input(self) -> None:
        """Drop whatever is pending (after a failed exchange, so a late reply of one
        motor is not taken for the next one's)."""

    def unread(self, data: bytes) -> None:
        """Push bytes back in front of the input (resync after a false header)."""
        raise NotImplementedError

    def exchange_into(self, packet: bytes | bytearray, reply: bytearray,
                      timeout: float) -> int:
        """Hot path: send `packet`, read up to len(reply) bytes into `reply`; the count,
        0 on timeout, or -1 when this transport has no fast path (use send / receive).
        Bytes that do not form a packet are for `unread` and `receive` to sort out."""
        return -1

    def exchange_batch(self, packets: bytes, ids: bytes, replies: bytearray,
                       timeout: float) -> tuple[int, int, str] | None:
        """Hot path for several motors in one call: `exchange_into` for each 34-byte packet
        in turn, stopping at the first reply that is not a valid 78-byte packet from its
        id. (done, nread, error): `done` motors answered (reply j at replies[78 j]); motor
        `done` (if < len(ids)) failed with `nread` bytes in its slot, or with the transport
        error `error` (non-empty). None: no batch path here."""
        return None

    @abstractmethod
    def close(self) -> None: ...


class FdTransport(Transport):
    """Stream transport on a file descriptor (a tty, or the master side of a pty)."""

    def __init__(self, fd: int) -> None:
        self._fd = fd
        self._buf = bytearray()
        self._poll = select.poll()
        self._poll.register(fd, select.POLLIN)
        self._iov: tuple[bytearray] = (bytearray(),)

    def fileno(self) -> int:
        return self._fd

    def send(self, packet: bytes | bytearray) -> None:
        view = memoryview(packet)
        try:
            while view:
                n = os.write(self._fd, view)
                view = view[n:]
        except OSError as e:  # EIO: the other side of a pty went away (an unplugged adapter)
            raise TransportError(f"write failed: {e}") from e

    def exchange_into(self, packet: bytes | bytearray, reply: bytearray,
                      timeout: float) -> int:
        """One write, one poll (the reply is not there yet right after the write: the
        motor needs a wire round trip, so reading first would only add an EAGAIN), one
        readv of exactly the reply size into the caller's buffer (no allocation)."""
        if self._buf:
            return -1  # pushed-back bytes pending: the general path handles them
        fd = self._fd
        try:
            n = os.write(fd, packet)
        except OSError as e:
            raise TransportError(f"write failed: {e}") from e
        if n != len(packet):  # a full output buffer: finish it the general way
            self.send(packet[n:])
        try:
            if not self._poll.poll(max(1, int(timeout * 1000 + 0.999))):
                return 0
            n = os.readv(fd, self._iov_for(reply))
        except BlockingIOError:
            return 0  # spurious wake-up: nothing read, the caller waits the general way
        except OSError as e:  # EIO: the other side of a pty went away
            raise TransportError(f"read failed: {e}") from e
        if not n:
            raise TransportError("end of file on the bus")
        return n

    def exchange_batch(self, packets: bytes, ids: bytes, replies: bytearray,
                       timeout: float) -> tuple[int, int, str] | None:
        """In C without the GIL (`_a1_exchange.c`): one write, poll, read and CRC check
        per motor, the GIL taken once for the bus's whole cycle."""
        res = exchange_buses([self], [packets], [ids], [replies], [timeout])
        return None if res is None else res[0]

    def _iov_for(self, reply: bytearray) -> tuple[bytearray]:
        iov = self._iov
        if iov[0] is not reply:
            iov = self._iov = (reply,)
        return iov

    def receive(self, size: int, timeout: float) -> bytes:
        buf = self._buf
        fd = self._fd
        if not buf:  # fast path: the whole reply in one read (two syscalls per poll)
            if not self._poll.poll(max(1, int(timeout * 1000 + 0.999))):
                return b""
            try:
                chunk = os.read(fd, 4096)
            except BlockingIOError:
                chunk = None  # spurious wake-up: the slow path below waits again
            except OSError as e:
                raise TransportError(f"read failed: {e}") from e
            if chunk is not None:
                if not chunk:
                    raise TransportError("end of file on the bus")
                if len(chunk) == size and chunk[0] == 0xFE and chunk[1] == 0xEE:
                    return chunk
                buf += chunk
        deadline = 0.0
        while True:
            if buf:
                i = buf.find(HEADER)
                if i > 0:
                    self.garbage_bytes += i
                    del buf[:i]
                elif i < 0:
                    keep = 1 if buf[-1] == _HEAD0 else 0  # a header split across reads
                    self.garbage_bytes += len(buf) - keep
                    del buf[: len(buf) - keep]
                if len(buf) >= size and i >= 0:
                    out = bytes(buf[:size])
                    del buf[:size]
                    return out
            if deadline == 0.0:
                deadline = time.monotonic() + timeout
                remaining = timeout
            else:
                remaining = deadline - time.monotonic()
                if remaining <= 0.0:
                    break
            ready, _, _ = select.select((fd,), (), (), remaining)
            if not ready:
                break
            try:
                chunk = os.read(fd, 4096)
            except BlockingIOError:
                continue
            except OSError as e:  # EIO: the other side of a pty went away
                raise TransportError(f"read failed: {e}") from e
            if not chunk:
                raise TransportError("end of file on the bus")
            buf += chunk
        out = bytes(buf) if buf[:2] == HEADER else b""
        buf.clear()
        return out

    def unread(self, data: bytes) -> None:
        self._buf[:0] = data

    def discard_input(self) -> None:
        self._buf.clear()
        try:
            while select.select((self._fd,), (), (), 0)[0]:
                if not os.read(self._fd, 4096):
                    break
        except OSError:
            pass

    def close(self) -> None:
        pass


class SerialTransport(FdTransport):
    """RS-485 through a USB adapter (FTDI FT232H/FT4232H), opened with pyserial.

    pyserial sets the custom 4.8 Mbaud (BOTHER) and raw mode; reads then go straight to
    the file descriptor with select() so that a poll costs two syscalls, not pyserial's
    Python read loop. Low-latency mode (FTDI latency timer 1 ms) is requested and a
    failure (a pty, a non-FTDI adapter) is only reported in `low_latency`.
    """

    def __init__(self, port: str, baudrate: int = 4_800_000) -> None:
        import serial

        try:
            self._serial = serial.Serial(port=port, baudrate=baudrate, timeout=0,
                                         write_timeout=0.1, exclusive=True)
        except (serial.SerialException, OSError, ValueError) as e:
            raise TransportError(f"cannot open serial port {reprlib.repr(port)}: "
                                 f"{str(e)[:160]}") from e
        self.low_latency = False
        try:
            self._serial.set_low_latency_mode(True)
            self.low_latency = True
        except (OSError, AttributeError, ValueError, NotImplementedError):
            pass
        super().__init__(self._serial.fileno())
        self.port = port

    def discard_input(self) -> None:
        self._buf.clear()
        try:
            termios.tcflush(self._fd, termios.TCIFLUSH)
        except termios.error:
            super().discard_input()

    def close(self) -> None:
        self._serial.close()


def _ms(timeout: float) -> int:
    return max(1, int(timeout * 1000 + 0.999))


def _batch_result(done: int, nread: int, err: int) -> tuple[int, int, str]:
    if err:  # EIO: the other side of a pty went away
        return done, 0, f"exchange failed: {os.strerror(err)}"
    if nread < 0:
        return done, 0, "end of file on the bus"
    return done, nread, ""


def can_exchange_buses(transports: list[Transport]) -> TypeGuard[list[FdTransport]]:
    """Whether the C exchange is built and every transport is a tty (a file descriptor)."""
    return _c_exchange_buses is not None and all(isinstance(t, FdTransport) for t in transports)


def exchange_buses(transports: list[Transport], packets: list[bytes], ids: list[bytes],
                   replies: list[bytearray], timeouts: list[float]
                   ) -> list[tuple[int, int, str]] | None:
    """`exchange_batch` of several tty buses at once from the calling thread (C
    `exchange_buses`: one poll() over the buses, each bus's next command written as soon as
    its reply is in). None if a bus cannot take this path (CAN, pushed-back bytes)."""
    if not can_exchange_buses(transports) or any(t._buf for t in transports):
        return None
    res = _c_exchange_buses(tuple(t.fileno() for t in transports), packets, ids, replies,
                            tuple(_ms(t) for t in timeouts))
    return [_batch_result(*r) for r in res]


_FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)


def _fd_length(n: int) -> int:
    return next(length for length in _FD_LENGTHS if length >= n)


class CanTransport(Transport):
    """A1 packets tunnelled over CAN / CAN-FD with python-can (see module docstring)."""

    def __init__(self, interface: str, channel: str, tx_id: int, rx_id: int,
                 fd: bool = False, **bus_kwargs: Any) -> None:
        import can

        self._can = can
        try:
            self._bus = can.Bus(interface=interface, channel=channel, fd=fd,
                                can_filters=[{"can_id": rx_id, "can_mask": 0x7FF,
                                              "extended": False}], **bus_kwargs)
        except (can.CanError, OSError, ValueError, ImportError) as e:
            raise TransportError(f"cannot open CAN {reprlib.repr(interface)}:{reprlib.repr(channel)}: "
                                 f"{str(e)[:160]}") from e
        self.fd = fd
        self.tx_id = tx_id
        self.rx_id = rx_id
        self._chunk = 63 if fd else 7
        self._seq = 0

    def send(self, packet: bytes) -> None:
        seq = self._seq = (self._seq + 1) & 0x0F
        chunk = self._chunk
        for index, start in enumerate(range(0, len(packet), chunk)):
            data = bytes(((index << 4) | seq,)) + packet[start:start + chunk]
            if self.fd:
                data = data.ljust(_fd_length(len(data)), b"\0")
            msg = self._can.Message(arbitration_id=self.tx_id, is_extended_id=False,
                                    data=data, is_fd=self.fd, bitrate_switch=self.fd)
            try:
                self._bus.send(msg, timeout=0.01)
            except self._can.CanError as e:
                raise TransportError(f"CAN send failed: {e}") from e

    def receive(self, size: int, timeout: float) -> bytes:
        deadline = time.monotonic() + timeout
        data = bytearray()
        seq = -1
        expect = 0
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                break
            try:
                msg = self._bus.recv(remaining)
            except self._can.CanError as e:
                raise TransportError(f"CAN receive failed: {e}") from e
            if msg is None:
                break
            if msg.arbitration_id != self.rx_id or msg.is_extended_id or not msg.data:
                continue
            head = msg.data[0]
            index, s = head >> 4, head & 0x0F
            if index == 0:
                if data:
                    self.framing_errors += 1
                data = bytearray(msg.data[1:])
                seq, expect = s, 1
            elif s == seq and index == expect:
                data += msg.data[1:]
                expect += 1
            else:
                self.framing_errors += 1
                data.clear()
                seq, expect = -1, 0
                continue
            if len(data) >= size:
                return bytes(data[:size])
        return bytes(data)

    def unread(self, data: bytes) -> None:
        pass  # CAN frames carry whole packets; nothing to resync within a stream

    def discard_input(self) -> None:
        while self._bus.recv(0) is not None:
            pass

    def close(self) -> None:
        self._bus.shutdown()


def open_transport(bus: object) -> Transport:
    """Open the transport a `config.BusConfig` describes."""
    from wow_orin_hw.config import BusConfig

    assert isinstance(bus, BusConfig)
    if bus.transport == "serial":
        return SerialTransport(bus.port, bus.baudrate)
    return CanTransport(bus.interface, bus.channel, bus.tx_id, bus.rx_id, bus.fd)
