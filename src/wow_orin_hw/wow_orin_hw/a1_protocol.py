"""Unitree A1 RS-485 packet codec (34-byte command, 78-byte feedback).

Values here are in the packet's own units: rotor side of the A1's 9.1 gear, protocol
stiffness/damping (see `units.py` for the conversion from the motor output and the joint).
The layout and CRC follow docs/a1_protocol.md. Encoding truncates toward zero like
the vendor SDK (so its byte vectors are reproduced exactly) but clamps first, so an
out-of-range value saturates instead of wrapping. Every malformed packet raises a
subclass of `A1ProtocolError` (a `ValueError`), never anything else.
"""

from __future__ import annotations

import array
import binascii
import struct
from typing import NamedTuple

HEADER = b"\xfe\xee"
COMMAND_SIZE = 34
FEEDBACK_SIZE = 78
BROADCAST_ID = 0xBB
MOTOR_IDS = (0, 1, 2)

MODE_IDLE = 0  # idle / brake
MODE_OPEN_LOOP = 5
MODE_FOC = 10  # closed-loop servo: the only mode the driver uses for motion
MODE_ID_CHANGE = 11
MODES = (MODE_IDLE, MODE_OPEN_LOOP, MODE_FOC, MODE_ID_CHANGE)

MERROR_OVERHEAT = 4  # the only MError code Unitree confirmed

# Fixed-point scales of the packet fields.
TAU_SCALE = 256.0
DQ_SCALE = 128.0
POS_SCALE = 16384.0 / 6.2832  # the vendor's constant, not 2*pi
KP_SCALE = 2048.0
KD_SCALE = 1024.0
GYRO_SCALE = 0.00107993176
ACC_SCALE = 0.0023911132

# Clamp limits (raw integers), so no value ever wraps.
_I16 = 32767
_I32 = 2**31 - 1

_CMD = struct.Struct("<BBBBBBBBIhhihhBBI")  # 30 bytes before the CRC
_FB = struct.Struct("<BBBBBBbBIhhfhfhhii3h3h3h3h3hBhbBbI")
_CMD_CRC_WORDS = 7
_FB_CRC_WORDS = 18
_BITREV = bytes(int(f"{i:08b}"[::-1], 2) for i in range(256))


class A1ProtocolError(ValueError):
    """Base of every codec error: a packet that must not be trusted."""


class PacketLengthError(A1ProtocolError):
    """Wrong packet size (e.g. the 67-of-78-byte short reply of a noisy bus)."""


class HeaderError(A1ProtocolError):
    """The packet does not start with 0xFE 0xEE."""


class CrcError(A1ProtocolError):
    """The stored CRC does not match the packet contents."""


class MotorIdError(A1ProtocolError):
    """Motor id outside 0..2 (or not the one that was addressed)."""


class CommandValueError(A1ProtocolError):
    """A command field that cannot be encoded (NaN, inf, unknown mode, bad id)."""


_WORDS_LE = {n: struct.Struct(f"<{n}I") for n in (7, 18)}
_WORDS_BE = {n: struct.Struct(f">{n}I") for n in (7, 18)}
_REV16 = [int(f"{i:016b}"[::-1], 2) for i in range(65536)]


def crc32_core(data: bytes | bytearray | memoryview, words: int) -> int:
    """STM32 hardware CRC over `words` little-endian 32-bit words, MSB first.

    Poly 0x04C11DB7, init 0xFFFFFFFF, no reflection, no final XOR. Computed with the C
    (reflected) zlib CRC on bit-reversed words: reflecting input and output of a CRC with
    a palindromic init turns one algorithm into the other, and it is ~20x faster than a
    Python bit loop (it runs twice per motor per control cycle).
    """
    le = _WORDS_LE.get(words) or struct.Struct(f"<{words}I")
    be = _WORDS_BE.get(words) or struct.Struct(f">{words}I")
    reg = binascii.crc32(be.pack(*le.unpack_from(data)).translate(_BITREV)) ^ 0xFFFFFFFF
    return (_REV16[reg & 0xFFFF] << 16) | _REV16[reg >> 16]


def crc32_core_reference(data: bytes, words: int) -> int:
    """Bit-by-bit form of the same CRC, straight from the description (for tests)."""
    crc = 0xFFFFFFFF
    for (word,) in struct.iter_unpack("<I", bytes(data[: 4 * words])):
        for bit in range(31, -1, -1):
            top = crc & 0x80000000
            crc = (crc << 1) & 0xFFFFFFFF
            if top ^ ((word >> bit & 1) << 31):
                crc ^= 0x04C11DB7
    return crc


_VALID_IDS = frozenset((*MOTOR_IDS, BROADCAST_ID))

# --- hot-path codec (used by the bus once per motor per cycle) -----------------------------
# The STM32 CRC of a packet followed by its own CRC word is 0 (non-reflected, no xorout), so
# a reply is checked without computing and comparing: its 18 CRC words plus the stored CRC
# are copied, bit-reversed per byte (`translate`, commutes with the copy), byte-swapped per
# word (`array.byteswap`), and zlib's reflected CRC of that must be 0 ^ 0xFFFFFFFF.
_CRC_OK = 0xFFFFFFFF
_crc32 = binascii.crc32
_CMD_HEAD = _CMD  # pack_into target layout, 30 bytes, then the CRC at offset 30
_CMD_CRC_AT = 30
_U32 = struct.Struct("<I")


class CommandEncoder:
    """Encodes commands into one preallocated 34-byte buffer (no per-call allocation
    beyond the CRC scratch); `encode` returns that buffer, valid until the next call.

    Same values, clamping, truncation and errors as `MotorCommand.pack()`.
    """

    __slots__ = ("buf", "_words", "_wbytes")

    def __init__(self) -> None:
        self.buf = bytearray(COMMAND_SIZE)
        self._words = array.array("I", bytes(4 * _CMD_CRC_WORDS))
        self._wbytes = memoryview(self._words).cast("B")

    def encode(self, motor_id: int, mode: int, tau: float, dq: float, q: float, kp: float,
               kd: float) -> bytearray:
        """Encode into `self.buf` (34 bytes with CRC) and return it."""
        if motor_id not in _VALID_IDS:
            raise CommandValueError(f"motor id {motor_id!r} is not 0, 1, 2 or 0xBB")
        if mode not in MODES:
            raise CommandValueError(f"mode {mode!r} is not one of {MODES}")
        t, w, p, kp_, kw = (tau * TAU_SCALE, dq * DQ_SCALE, q * POS_SCALE, kp * KP_SCALE,
                            kd * KD_SCALE)
        if (t - t) != 0.0 or (w - w) != 0.0 or (p - p) != 0.0 or (kp_ - kp_) != 0.0 \
                or (kw - kw) != 0.0:
            raise CommandValueError(f"non-finite command value in {(tau, dq, q, kp, kd)}")
        buf = self.buf
        _CMD_HEAD.pack_into(
            buf, 0, 0xFE, 0xEE, motor_id, 0, mode, 0xFF, 0, 0, 0,
            int(-_I16 if t < -_I16 else _I16 if t > _I16 else t),
            int(-_I16 if w < -_I16 else _I16 if w > _I16 else w),
            int(-_I32 if p < -_I32 else _I32 if p > _I32 else p),
            int(0 if kp_ < 0 else _I16 if kp_ > _I16 else kp_),
            int(0 if kw < 0 else _I16 if kw > _I16 else kw),
            0, 0, 0)
        wb = self._wbytes
        wb[:] = buf[:28].translate(_BITREV)
        self._words.byteswap()
        reg = _crc32(wb) ^ 0xFFFFFFFF
        _U32.pack_into(buf, _CMD_CRC_AT, (_REV16[reg & 0xFFFF] << 16) | _REV16[reg >> 16])
        return buf


class FeedbackChecker:
    """Validates a 78-byte reply in place (header, CRC, id) without building anything."""

    __slots__ = ("_words", "_wbytes")

    def __init__(self) -> None:
        self._words = array.array("I", bytes(4 * (_FB_CRC_WORDS + 1)))
        self._wbytes = memoryview(self._words).cast("B")

    def crc_ok(self, data: bytes | bytearray) -> bool:
        """True if the stored CRC (bytes 74..77) matches words 0..17 of a 78-byte reply."""
        t = data.translate(_BITREV)
        wb = self._wbytes
        wb[:72] = t[:72]
        wb[72:] = t[74:78]
        self._words.byteswap()
        return _crc32(wb) == _CRC_OK


def feedback_from_checked(data: bytes | bytearray, offset: int = 0) -> MotorFeedback:
    """MotorFeedback of a reply already checked (FeedbackChecker.crc_ok, header, id),
    starting at `offset` in `data`."""
    return _tuple_new(MotorFeedback, _FB.unpack_from(data, offset))


_tuple_new = tuple.__new__


def _fix(value: float, scale: float, lo: int, hi: int) -> int:
    """Scale, clamp, then truncate toward zero (the vendor's rounding)."""
    raw = value * scale
    if raw > hi:
        return hi
    if raw < lo:
        return lo
    return int(raw)


class MotorCommand(NamedTuple):
    """One host -> motor command in protocol (rotor-side) units.

    A NamedTuple (immutable, cheap to build and compare: the bus reuses the last packet
    when a motor's command did not change).

    tau: rotor feed-forward torque (N·m), dq: rotor speed (rad/s), q: rotor angle (rad),
    kp / kd: protocol stiffness / damping (K_P, K_W before their x2048 / x1024 scaling).
    """

    motor_id: int
    mode: int = MODE_FOC
    tau: float = 0.0
    dq: float = 0.0
    q: float = 0.0
    kp: float = 0.0
    kd: float = 0.0

    def pack(self) -> bytes:
        """34 wire bytes with CRC; values clamped to the field ranges before encoding."""
        if self.motor_id not in _VALID_IDS:
            raise CommandValueError(f"motor id {self.motor_id!r} is not 0, 1, 2 or 0xBB")
        if self.mode not in MODES:
            raise CommandValueError(f"mode {self.mode!r} is not one of {MODES}")
        t, w, p, kp, kw = (self.tau * TAU_SCALE, self.dq * DQ_SCALE, self.q * POS_SCALE,
                           self.kp * KP_SCALE, self.kd * KD_SCALE)
        if (t - t) != 0.0 or (w - w) != 0.0 or (p - p) != 0.0 or (kp - kp) != 0.0 \
                or (kw - kw) != 0.0:  # x - x is NaN exactly for NaN and +-inf
            raise CommandValueError(
                f"non-finite command value in {(self.tau, self.dq, self.q, self.kp, self.kd)}")
        # Clamp, then int() truncates toward zero like the vendor.
        body = _CMD.pack(
            0xFE, 0xEE, self.motor_id, 0, self.mode, 0xFF, 0, 0, 0,
            int(-_I16 if t < -_I16 else _I16 if t > _I16 else t),
            int(-_I16 if w < -_I16 else _I16 if w > _I16 else w),
            int(-_I32 if p < -_I32 else _I32 if p > _I32 else p),
            int(0 if kp < 0 else _I16 if kp > _I16 else kp),
            int(0 if kw < 0 else _I16 if kw > _I16 else kw),
            0, 0, 0,
        )
        return body + crc32_core(body, _CMD_CRC_WORDS).to_bytes(4, "little")

    @classmethod
    def unpack(cls, data: bytes | bytearray | memoryview) -> MotorCommand:
        """Decode a command (what the emulator, i.e. the motor side, does)."""
        fields = _check(data, COMMAND_SIZE, _CMD_CRC_WORDS)
        (_, _, mid, _, mode, _, _, _, _, t, w, pos, kp, kw, _, _, _) = _CMD.unpack_from(fields)
        if mid not in MOTOR_IDS and mid != BROADCAST_ID:
            raise MotorIdError(f"command for motor id {mid}")
        return cls(mid, mode, t / TAU_SCALE, w / DQ_SCALE, pos / POS_SCALE,
                   kp / KP_SCALE, kw / KD_SCALE)


def _check(data: bytes | bytearray | memoryview, size: int, crc_words: int) -> bytes:
    """Length, header and CRC checks shared by both directions."""
    if type(data) is not bytes:
        if not isinstance(data, bytes | bytearray | memoryview):
            raise PacketLengthError(f"expected bytes, got {type(data).__name__}")
        data = bytes(data)
    if len(data) != size:
        raise PacketLengthError(f"packet is {len(data)} bytes, expected {size}")
    if data[0] != 0xFE or data[1] != 0xEE:
        raise HeaderError(f"bad header {data[:2].hex(' ')}, expected fe ee")
    stored = int.from_bytes(data[-4:], "little")
    computed = crc32_core(data, crc_words)
    if stored != computed:
        raise CrcError(f"CRC {stored:08x} stored, {computed:08x} computed")
    return data


class MotorFeedback(NamedTuple):
    """Every field of the 78-byte reply, raw; properties give physical rotor units.

    A NamedTuple, not a dataclass: it is built 9 times per control cycle and must be cheap.
    """

    head0: int
    head1: int
    motor_id: int
    reserved0: int
    mode: int
    read_bit: int
    temperature: int  # °C
    error: int  # MError flags; 4 = overheat
    read: int
    t_raw: int
    w_raw: int
    lw: float  # filtered rotor speed (rad/s)
    w2_raw: int
    lw2: float
    acc_raw: int
    out_acc_raw: int
    pos_raw: int
    pos2_raw: int
    gyro_x: int
    gyro_y: int
    gyro_z: int
    acc_x: int
    acc_y: int
    acc_z: int
    foot_gyro_x: int
    foot_gyro_y: int
    foot_gyro_z: int
    foot_acc_x: int
    foot_acc_y: int
    foot_acc_z: int
    foot_mag_x: int
    foot_mag_y: int
    foot_mag_z: int
    f_temp: int
    force16: int
    force8: int
    f_error: int
    reserved1: int
    crc: int

    @property
    def tau(self) -> float:
        """Rotor torque (N·m)."""
        return self.t_raw / TAU_SCALE

    @property
    def dq(self) -> float:
        """Rotor speed (rad/s), unfiltered."""
        return self.w_raw / DQ_SCALE

    @property
    def q(self) -> float:
        """Rotor angle (rad), multi-turn."""
        return self.pos_raw / POS_SCALE

    @property
    def acc(self) -> int:
        """Rotor acceleration (raw, as the SDK reports it)."""
        return self.acc_raw

    @property
    def gyro(self) -> tuple[float, float, float]:
        """Motor IMU angular velocity (rad/s)."""
        return (self.gyro_x * GYRO_SCALE, self.gyro_y * GYRO_SCALE, self.gyro_z * GYRO_SCALE)

    @property
    def accel(self) -> tuple[float, float, float]:
        """Motor IMU linear acceleration (m/s²)."""
        return (self.acc_x * ACC_SCALE, self.acc_y * ACC_SCALE, self.acc_z * ACC_SCALE)

    @property
    def overheated(self) -> bool:
        return bool(self.error & MERROR_OVERHEAT)

    @classmethod
    def unpack(cls, data: bytes | bytearray | memoryview) -> MotorFeedback:
        """Decode and validate a reply; raises an A1ProtocolError subclass if invalid."""
        fb = cls._make(_FB.unpack(_check(data, FEEDBACK_SIZE, _FB_CRC_WORDS)))
        if fb.motor_id not in MOTOR_IDS:
            raise MotorIdError(f"reply from motor id {fb.motor_id}")
        return fb

    @classmethod
    def build(cls, motor_id: int, mode: int = MODE_FOC, temperature: int = 25, error: int = 0,
              tau: float = 0.0, dq: float = 0.0, q: float = 0.0, **raw: int | float) -> bytes:
        """Encode a reply from rotor-unit values (the emulator's side); extra raw fields
        may be given by name (e.g. acc_raw=12, gyro_x=100)."""
        fields: dict[str, int | float] = dict.fromkeys(cls._fields, 0)
        fields.update(head0=0xFE, head1=0xEE, motor_id=motor_id, mode=mode,
                      temperature=max(-128, min(127, int(temperature))), error=error,
                      t_raw=_fix(tau, TAU_SCALE, -_I16 - 1, _I16),
                      w_raw=_fix(dq, DQ_SCALE, -_I16 - 1, _I16),
                      pos_raw=_fix(q, POS_SCALE, -_I32 - 1, _I32), lw=float(dq), lw2=0.0)
        fields.update(raw)
        body = _FB.pack(*(fields[f] for f in cls._fields))
        crc = crc32_core(body, _FB_CRC_WORDS)
        return body[:-4] + crc.to_bytes(4, "little")
