"""Driver + emulator in one process: pty and python-can transports, faults and resync."""

from __future__ import annotations

import os
import threading
import time
import tty
import uuid

import pytest

from wow_orin_description import load_robot
from wow_orin_hw import bus, transport
from wow_orin_hw.a1_protocol import MODE_FOC, MotorCommand, MotorFeedback
from wow_orin_hw.bus import BusWorker
from wow_orin_hw.config import load_bus_map, parse_bus_map
from wow_orin_hw.driver import A1Driver
from wow_orin_hw.emulator import Emulator
from wow_orin_hw.transport import CanTransport, FdTransport, TransportError

ROBOT = load_robot()
N = ROBOT.num_joints
GEAR = ROBOT.a1.gear_ratio


def can_bus_map(interface: str, channel: str, fd: bool) -> dict:
    names = ROBOT.joint_names
    return {"buses": [
        {"name": f"can{b}", "transport": "can", "interface": interface, "channel": channel,
         "fd": fd, "tx_id": 0x140 + 2 * b, "rx_id": 0x141 + 2 * b, "reply_timeout_s": 0.05,
         "motors": [{"id": k, "joint": names[3 * b + k], "direction": (-1) ** k,
                     "offset": 0.1 * k} for k in range(3)]}
        for b in range(3)]}


def run(driver: A1Driver, cycles: int = 3):
    r = None
    for _ in range(cycles):
        r = driver.cycle(MODE_FOC, [0.1] * N, [0.2] * N, [1.0] * N, [20.0] * N, [1.0] * N)
    return r


@pytest.fixture(params=["threads/c", "threads/python", "single_thread/c"])
def pty_rig(request, monkeypatch):
    """The driver over emulated pty buses: one thread per bus with the C exchange and with
    the pure-Python one, and one thread for all buses (C); all must classify and count
    every fault alike."""
    polling, path = request.param.split("/")
    if path == "python":
        monkeypatch.setattr(transport, "_c_exchange_buses", None)
        monkeypatch.setattr(bus, "_c_encode", None)
    else:
        assert transport.FAST_PATH == "c", "the C exchange was not built (setup.py ext_modules)"
    raw = load_bus_map().to_dict()
    raw["polling"] = polling
    for b in raw["buses"]:
        b["reply_timeout_s"] = 0.05
    emu = Emulator(parse_bus_map(raw), frozen=True).start()
    driver = A1Driver(emu.host_bus_map())
    assert driver.buses.single_thread == (polling == "single_thread")
    yield emu, driver
    driver.close()
    emu.stop()


def test_pty_commands_arrive_with_rotor_values(pty_rig) -> None:
    emu, driver = pty_rig
    r = run(driver)
    assert all(fb is not None for fb in r.feedback)
    for i, (bi, mid) in enumerate(driver.slots):
        got = emu.motor(f"{driver.busmap.buses[bi].name}/{mid}").last_command
        want = driver.drives[i].to_rotor(0.1, 0.2, 1.0, 20.0, 1.0)
        assert got["mode"] == MODE_FOC
        assert got["q"] == pytest.approx(want.q, abs=6.2832 / 16384)
        assert got["dq"] == pytest.approx(want.dq, abs=1 / 128)
        assert got["tau"] == pytest.approx(want.tau, abs=1 / 256)
        assert got["kp"] == pytest.approx(want.kp, abs=1 / 2048)
        assert got["kd"] == pytest.approx(want.kd, abs=1 / 1024)


@pytest.mark.parametrize("fault, counter", [
    ({"drop_every": 2}, "timeouts"),
    ({"crc_every": 2}, "crc_errors"),
    ({"short_every": 2}, "short_packets"),
])
def test_intermittent_faults_are_counted_and_retried(pty_rig, fault, counter) -> None:
    emu, driver = pty_rig
    emu.apply_control({"motors": {"bus1/1": fault}})
    for _ in range(6):
        r = run(driver, 1)
        assert r.feedback[4] is not None  # left_ankle: the retry got through every cycle
    st = driver.stats(4)
    assert getattr(st, counter) >= 2 and st.retries >= 2 and st.consecutive_failures == 0
    assert all(driver.stats(i).retries == 0 for i in range(N) if i != 4)


def test_disconnected_motor_fails_every_cycle(pty_rig) -> None:
    emu, driver = pty_rig
    emu.apply_control({"motors": {"bus2/2": {"disconnected": True}}})
    run(driver, 3)
    assert driver.stats(8).consecutive_failures == 3
    assert driver.stats(8).timeouts == 6  # 2 attempts per cycle
    emu.apply_control({"motors": {}})
    run(driver, 1)
    assert driver.stats(8).consecutive_failures == 0


def test_a_hung_bus_counts_as_failed_cycles_for_its_motors() -> None:
    """A bus thread stuck past the cycle budget (a USB-serial driver blocked in a write)
    is skipped; its motors get no command and are not heard, so each skipped cycle counts
    as a failed one for them, and a bus that hangs for good trips the safety like a silent
    motor; once it answers in time again the count starts over."""
    raw = load_bus_map().to_dict()
    raw["polling"] = "threads"
    for b in raw["buses"]:
        b["reply_timeout_s"] = 0.01
    emu = Emulator(parse_bus_map(raw), frozen=True).start()
    driver = A1Driver(emu.host_bus_map())
    stuck, release = driver.buses.workers[1], threading.Event()
    healthy_poll = stuck.poll_values
    on_bus1 = [i for i, (bi, _) in enumerate(driver.slots) if bi == 1]
    try:
        run(driver, 1)
        assert [driver.failed_cycles(i) for i in range(N)] == [0] * N

        def hung(*args):
            release.wait(10.0)
            return healthy_poll(*args)

        stuck.poll_values = hung
        for k in (1, 2, 3):
            r = run(driver, 1)
            assert [r.feedback[i] for i in on_bus1] == [None] * len(on_bus1)
            assert [driver.failed_cycles(i) for i in on_bus1] == [k] * len(on_bus1)
            assert all(driver.failed_cycles(i) == 0 for i in range(N) if i not in on_bus1)
        # Back, with one of its motors silent: that motor's count goes on, never drops.
        silent, rest = on_bus1[0], on_bus1[1:]
        emu.apply_control({"motors": {f"bus1/{driver.slots[silent][1]}": {"disconnected": True}}})
        stuck.poll_values = healthy_poll
        release.set()
        counts, end = [3], time.monotonic() + 5.0
        while time.monotonic() < end:  # missed cycles while it finishes, then in time
            r = run(driver, 1)
            counts.append(driver.failed_cycles(silent))
            if all(r.feedback[i] is not None for i in rest):
                break
            time.sleep(0.005)  # the control period: the late poll needs wall time to end
        assert all(r.feedback[i] is not None for i in rest), counts
        assert counts == sorted(counts) and counts[-1] >= 5, counts
        assert [driver.failed_cycles(i) for i in range(N) if i != silent] == [0] * (N - 1)
    finally:
        release.set()
        driver.close()
        emu.stop()


def test_late_reply_is_skipped_not_taken_for_the_next_motor(pty_rig) -> None:
    emu, driver = pty_rig
    emu.apply_control({"motors": {"bus0/0": {"delay_s": 0.08}}})  # > 50 ms timeout
    r = run(driver, 3)
    assert r.feedback[1] is not None and r.feedback[1].motor_id == 1
    assert driver.stats(0).timeouts >= 2


def test_overheat_flag_and_state_reach_the_host(pty_rig) -> None:
    emu, driver = pty_rig
    emu.apply_control({"motors": {"bus1/0": {"overheat": True, "q_r": 3.0, "dq_r": -1.0}}})
    r = run(driver, 1)
    fb = r.feedback[3]
    assert fb.overheated and fb.temperature == 95
    ratio = ROBOT.joint("left_knee").transmission_ratio
    assert r.position[3] == pytest.approx(3.0 / GEAR / ratio, abs=1e-3)
    assert r.velocity[3] == pytest.approx(-1.0 / GEAR / ratio, abs=1e-2)


def _pty_pair() -> tuple[FdTransport, int]:
    master, slave = os.openpty()
    tty.setraw(slave)
    return FdTransport(slave), master


def test_resync_on_garbage_and_short_reads() -> None:
    host, motor = _pty_pair()
    reply = MotorFeedback.build(1, q=1.0)
    # Garbage with a false header first, then a valid reply split in three writes.
    os.write(motor, b"\x00\x13\xfe\xee\x01garbage" + reply[:10])
    os.write(motor, reply[10:50])
    os.write(motor, reply[50:])
    w = BusWorker(parse_bus_map(load_bus_map().to_dict()).buses[0], host)
    w.config = w.config.__class__(**{**w.config.__dict__, "reply_timeout_s": 0.2})
    w.transport.send = lambda packet: None  # only the receive side under test
    fb = w.exchange(MotorCommand(1))
    assert fb is not None and fb.q == pytest.approx(1.0, abs=1e-3)
    assert host.garbage_bytes >= 2
    # A short packet (67 of 78 bytes) and then silence: classified short, not a hang.
    os.write(motor, reply[:67])
    assert w.exchange(MotorCommand(1)) is None
    assert w.stats[1].short_packets >= 1
    os.close(motor)
    os.close(host.fileno())


@pytest.mark.parametrize("fd", [False, True], ids=["classic", "fd"])
def test_can_virtual_tunnel(fd: bool) -> None:
    emu = Emulator(parse_bus_map(can_bus_map("virtual", f"t{uuid.uuid4().hex}", fd)),
                   frozen=True).start()
    driver = A1Driver(emu.host_bus_map())
    try:
        emu.apply_control({"motors": {"can1/2": {"q_r": 2.0}, "can0/0": {"crc_every": 2}}})
        r = run(driver, 4)
        assert all(fb is not None for fb in r.feedback)
        d = driver.drives[5]  # right_hip_yaw: can1 id 2, direction +1, offset 0.2
        assert r.position[5] == pytest.approx((2.0 / GEAR - 0.2) / d.ratio, abs=1e-3)
        got = emu.motor("can2/1").last_command
        want = driver.drives[7].to_rotor(0.1, 0.2, 1.0, 20.0, 1.0)
        assert got["q"] == pytest.approx(want.q, abs=6.2832 / 16384)
        assert got["kp"] == pytest.approx(want.kp, abs=1 / 2048)
        assert driver.stats(0).crc_errors >= 1 and driver.stats(0).consecutive_failures == 0
    finally:
        driver.close()
        emu.stop()


def test_can_frame_counts() -> None:
    """Classic CAN: 5 frames per command, 12 per reply; CAN-FD: 1 and 2 (README)."""
    import can

    for fd, n_cmd, n_reply in ((False, 5, 12), (True, 1, 2)):
        ch = f"c{uuid.uuid4().hex}"
        host = CanTransport("virtual", ch, 0x140, 0x141, fd=fd)
        spy = can.Bus(interface="virtual", channel=ch)
        bridge = CanTransport("virtual", ch, 0x141, 0x140, fd=fd)
        host.send(MotorCommand(0).pack())
        assert bridge.receive(34, 0.5) == MotorCommand(0).pack()
        bridge.send(MotorFeedback.build(0))
        assert host.receive(78, 0.5) == MotorFeedback.build(0)
        frames = []
        while (m := spy.recv(0.05)) is not None:
            frames.append(m)
        assert [m.arbitration_id for m in frames] == [0x140] * n_cmd + [0x141] * n_reply
        for b in (host, bridge, spy):
            b.shutdown() if b is spy else b.close()


def test_socketcan_vcan() -> None:
    import can

    try:
        can.Bus(interface="socketcan", channel="vcan0").shutdown()
    except (OSError, can.CanError, ValueError) as e:
        pytest.skip(f"no socketcan vcan0 here ({e}); needs `ip link add vcan0 type vcan`")
    emu = Emulator(parse_bus_map(can_bus_map("socketcan", "vcan0", False)), frozen=True).start()
    driver = A1Driver(emu.host_bus_map())
    try:
        assert all(fb is not None for fb in run(driver, 2).feedback)
    finally:
        driver.close()
        emu.stop()


def test_unopenable_port_is_a_clear_error() -> None:
    with pytest.raises(TransportError, match="/dev/does-not-exist"):
        A1Driver(load_bus_map().with_ports({"bus0": "/dev/does-not-exist"}))
