"""The A1 codec against the vendor vectors (test/data/a1_vectors.txt) byte for byte, clamping, fuzzing."""

from __future__ import annotations

import math
import struct
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wow_orin_hw.a1_protocol import (
    BROADCAST_ID,
    FEEDBACK_SIZE,
    A1ProtocolError,
    CommandValueError,
    CrcError,
    HeaderError,
    MotorCommand,
    MotorFeedback,
    PacketLengthError,
    crc32_core,
    crc32_core_reference,
)

VECTORS = Path(__file__).with_name("data") / "a1_vectors.txt"


def load_vectors() -> dict[str, bytes]:
    """label -> bytes, for every 'A1 ...' entry (and the Go1 capture, same family)."""
    out: dict[str, bytes] = {}
    lines = VECTORS.read_text().splitlines()
    for i, line in enumerate(lines):
        if line.startswith(("A1 ", "Go1-robot")):
            out[line.strip()] = bytes.fromhex(lines[i + 1].strip())
    return out


# The command each A1 command vector encodes (protocol units, straight from its label).
COMMANDS = {
    "A1 BRAKE id0": MotorCommand(0, 0),
    "A1 FOC id0 all-zero": MotorCommand(0, 10),
    "A1 FOC id1 tau=1.5 dq=-3.25 q=2 kp=0.1 kd=3": MotorCommand(1, 10, 1.5, -3.25, 2.0, 0.1, 3.0),
    "A1 FOC broadcast 0xBB zero": MotorCommand(BROADCAST_ID, 10),
    "A1 mode 11 (ID-change 'pulsator') broadcast": MotorCommand(BROADCAST_ID, 11),
}
FEEDBACK_LABEL = next(k for k in load_vectors() if k.startswith("A1 feedback"))


def test_every_a1_vector_is_covered() -> None:
    a1 = {k for k in load_vectors() if k.startswith("A1 ")}
    assert a1 == set(COMMANDS) | {FEEDBACK_LABEL}


@pytest.mark.parametrize("label", sorted(COMMANDS))
def test_command_vector_packs_byte_for_byte(label: str) -> None:
    assert COMMANDS[label].pack() == load_vectors()[label]


@pytest.mark.parametrize("label", sorted(COMMANDS))
def test_command_vector_unpacks(label: str) -> None:
    got = MotorCommand.unpack(load_vectors()[label])
    want = COMMANDS[label]
    assert (got.motor_id, got.mode) == (want.motor_id, want.mode)
    # Within one quantisation step (the vendor truncates).
    assert got.tau == pytest.approx(want.tau, abs=1 / 256)
    assert got.dq == pytest.approx(want.dq, abs=1 / 128)
    assert got.q == pytest.approx(want.q, abs=6.2832 / 16384)
    assert got.kp == pytest.approx(want.kp, abs=1 / 2048)
    assert got.kd == pytest.approx(want.kd, abs=1 / 1024)


def test_feedback_vector_decodes_to_vendor_values() -> None:
    raw = load_vectors()[FEEDBACK_LABEL]
    fb = MotorFeedback.unpack(raw)
    assert (fb.motor_id, fb.mode, fb.temperature, fb.error) == (1, 10, 35, 0)
    assert fb.tau == 1.25
    assert fb.dq == -3.5
    assert fb.q == pytest.approx(1.9999321699142456, abs=1e-6)  # vendor: float32 maths
    assert fb.lw == pytest.approx(-3.4000000953674316, abs=0)
    assert fb.acc == 12
    assert fb.gyro == pytest.approx([0.107993, -0.215986, 0.32398], abs=1e-5)
    assert fb.accel == pytest.approx([0.0, 0.0, 9.808347], abs=1e-5)
    assert (fb.t_raw, fb.w_raw, fb.pos_raw) == (320, -448, 5215)
    assert (fb.gyro_x, fb.gyro_y, fb.gyro_z, fb.acc_z) == (100, -200, 300, 4102)


def test_feedback_vector_is_rebuilt_byte_for_byte() -> None:
    raw = load_vectors()[FEEDBACK_LABEL]
    built = MotorFeedback.build(1, mode=10, temperature=35, tau=1.25, dq=-3.5, q=0.0,
                                lw=struct.unpack("<f", raw[16:20])[0], acc_raw=12,
                                pos_raw=5215, gyro_x=100, gyro_y=-200, gyro_z=300, acc_z=4102)
    assert built == raw


def test_go1_capture_crc() -> None:
    raw = next(v for k, v in load_vectors().items() if k.startswith("Go1-robot"))
    assert crc32_core(raw, 7).to_bytes(4, "little") == bytes.fromhex("b02833b2") == raw[30:]
    assert crc32_core_reference(raw, 7) == crc32_core(raw, 7)
    assert MotorCommand.unpack(raw).mode == 0


@settings(max_examples=200, deadline=None)
@given(st.binary(min_size=72, max_size=72))
def test_fast_crc_equals_bitwise_reference(data: bytes) -> None:
    assert crc32_core(data, 18) == crc32_core_reference(data, 18)
    assert crc32_core(data, 7) == crc32_core_reference(data, 7)


def test_pack_clamps_instead_of_wrapping() -> None:
    big = MotorCommand.unpack(MotorCommand(2, 10, 1e6, -1e6, 1e12, 1e3, -5.0).pack())
    assert big.tau == pytest.approx(32767 / 256)
    assert big.dq == pytest.approx(-32767 / 128)
    assert big.q > 0 and big.q == pytest.approx((2**31 - 1) / (16384 / 6.2832))
    assert big.kp == pytest.approx(32767 / 2048)
    assert big.kd == 0.0  # negative damping clamps to zero


@pytest.mark.parametrize("bad", [
    dict(tau=math.nan), dict(q=math.inf), dict(kd=-math.inf), dict(mode=3), dict(motor_id=7),
])
def test_unencodable_command_raises_typed_error(bad: dict) -> None:
    args = dict(motor_id=0, mode=10) | bad
    with pytest.raises(CommandValueError):
        MotorCommand(**args).pack()


def _valid_feedback() -> bytes:
    return load_vectors()[FEEDBACK_LABEL]


def _reference_is_valid(data: bytes) -> bool:
    """Independent statement of validity: size, header, CRC (bitwise), id 0..2."""
    return (len(data) == FEEDBACK_SIZE and data[:2] == b"\xfe\xee"
            and int.from_bytes(data[74:78], "little") == crc32_core_reference(data, 18)
            and data[2] in (0, 1, 2))


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=120))
def test_fuzz_random_bytes_never_crash_the_decoder(data: bytes) -> None:
    try:
        MotorFeedback.unpack(data)
    except A1ProtocolError:
        assert not _reference_is_valid(data)
    else:
        assert _reference_is_valid(data)
    try:
        MotorCommand.unpack(data)
    except A1ProtocolError:
        pass


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 77), st.integers(1, 255)), min_size=1, max_size=4),
       st.integers(-3, 3))
def test_fuzz_mutated_packets_raise_the_typed_error(flips: list[tuple[int, int]],
                                                    resize: int) -> None:
    data = bytearray(_valid_feedback())
    for pos, mask in flips:
        data[pos] ^= mask
    if resize > 0:
        data += bytes(resize)
    elif resize < 0:
        del data[resize:]
    data = bytes(data)
    valid = _reference_is_valid(data)
    try:
        fb = MotorFeedback.unpack(data)
    except A1ProtocolError as e:
        assert isinstance(e, ValueError)
        assert not valid
    else:
        assert valid
        assert fb.motor_id in (0, 1, 2)


def test_specific_errors() -> None:
    good = _valid_feedback()
    with pytest.raises(PacketLengthError):
        MotorFeedback.unpack(good[:67])  # the short reply of docs/a1_protocol.md
    with pytest.raises(HeaderError):
        MotorFeedback.unpack(b"\xfd" + good[1:])
    with pytest.raises(CrcError):
        MotorFeedback.unpack(good[:10] + bytes((good[10] ^ 1,)) + good[11:])
    with pytest.raises(PacketLengthError):
        MotorFeedback.unpack("not bytes")  # type: ignore[arg-type]
    # Bytes 72-73 are outside the CRC (docs/a1_protocol.md#crc): a change there stays valid.
    assert MotorFeedback.unpack(good[:72] + b"\x01\x02" + good[74:]).f_error == 1


def test_hot_path_codec_matches_the_public_api_and_the_reference_crc() -> None:
    import os
    import random

    from wow_orin_hw.a1_protocol import CommandEncoder, FeedbackChecker, feedback_from_checked

    rng = random.Random(6)
    enc, chk = CommandEncoder(), FeedbackChecker()
    for _ in range(2000):
        args = (rng.choice([0, 1, 2, 0xBB]), rng.choice([0, 5, 10, 11]), rng.uniform(-200, 200),
                rng.uniform(-300, 300), rng.uniform(-1e6, 1e6), rng.uniform(-1, 20),
                rng.uniform(-1, 40))
        assert bytes(enc.encode(*args)) == MotorCommand(*args).pack()
        data = bytearray(os.urandom(78))
        data[74:78] = crc32_core_reference(bytes(data), 18).to_bytes(4, "little")
        assert chk.crc_ok(data)
        i = rng.randrange(78)
        data[i] ^= 1 << rng.randrange(8)
        assert chk.crc_ok(data) == (i in (72, 73))  # bytes 72, 73 are outside the CRC
    good = MotorFeedback.build(1, tau=1.25, dq=-3.5, q=2.0)
    assert chk.crc_ok(good) and feedback_from_checked(good) == MotorFeedback.unpack(good)
    with pytest.raises(CommandValueError):
        enc.encode(1, 10, math.nan, 0.0, 0.0, 0.0, 0.0)


@settings(max_examples=400, deadline=None)
@given(st.sampled_from([0, 1, 2, 0xBB, 3, 255]), st.sampled_from([0, 5, 10, 11, 3]),
       *[st.floats(allow_nan=True, allow_infinity=True, width=64) for _ in range(5)])
def test_c_encoder_matches_python_byte_for_byte(motor_id, mode, tau, dq, q, kp, kd) -> None:
    """The C hot path (`_a1_exchange.encode`) gives MotorCommand.pack's bytes, clamping
    included, and refuses (None) exactly what pack rejects with the typed error."""
    from wow_orin_hw import _a1_exchange

    args = (motor_id, mode, tau, dq, q, kp, kd)
    got = _a1_exchange.encode(*args)
    try:
        want = MotorCommand(*args).pack()
    except CommandValueError:
        assert got is None
    else:
        assert got == want


@settings(max_examples=200, deadline=None)
@given(st.binary(min_size=72, max_size=72))
def test_c_crc_equals_bitwise_reference(data: bytes) -> None:
    from wow_orin_hw import _a1_exchange

    assert _a1_exchange.crc32_core(data, 18) == crc32_core_reference(data, 18)
    assert _a1_exchange.crc32_core(data, 7) == crc32_core_reference(data, 7)
