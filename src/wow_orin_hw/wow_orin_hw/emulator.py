"""A1 motor emulator: answers commands on pseudo-terminals or CAN like real A1 motors.

Each emulated motor integrates a rotor model (rotor inertia through the 9.1 gear plus a
load inertia at the output, viscous friction) under the firmware's PD law in rotor units:

    tau_r = T + 26.07·K_P·(Pos − q_r) + K_W/100·(W − dq_r),   |tau_r| <= peak / gear

and replies with a correctly encoded 78-byte packet. Faults can be injected per motor
(dropped replies, corrupted CRC, short 67-byte packets, delays, the overheat flag,
temperature, a disconnected motor) through a JSON control file; what each motor received
is written to a JSON state file, so tests can check the rotor-side values exactly.

Control file: {"seq": n, "motors": {"bus0/1": {"drop_every": 3, "crc_every": 0,
"short_every": 0, "delay_s": 0.0, "overheat": false, "temperature": 30,
"disconnected": false, "q_r": 1.0, "dq_r": 0.0, "frozen": true}}}. It is re-read when
its `seq` changes; a motor not listed has no faults. `seq` is echoed as `control_seq` in the
state once applied.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import threading
import time
import tty
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from wow_orin_description import load_robot
from wow_orin_hw.a1_protocol import (
    BROADCAST_ID,
    COMMAND_SIZE,
    MERROR_OVERHEAT,
    MODE_FOC,
    A1ProtocolError,
    MotorCommand,
    MotorFeedback,
)
from wow_orin_hw.config import BusConfig, BusMap, load_bus_map
from wow_orin_hw.transport import CanTransport, FdTransport, Transport, TransportError
from wow_orin_hw.units import KD_FACTOR, KP_FACTOR

SHORT_REPLY = 67  # the field failure in a1_protocol.md


@dataclass
class Faults:
    drop_every: int = 0  # every n-th command gets no reply (1: none answered)
    crc_every: int = 0  # every n-th reply with a corrupted CRC
    short_every: int = 0  # every n-th reply cut to 67 bytes
    delay_s: float = 0.0  # every reply this late
    overheat: bool = False  # MError 4 and 95 °C
    temperature: int = 30
    disconnected: bool = False  # hears nothing, answers nothing


@dataclass
class EmulatedMotor:
    """Rotor model of one A1 behind its gear, under the firmware PD law."""

    motor_id: int
    gear: float
    rotor_inertia: float
    peak_torque: float  # at the output
    load_inertia: float = 0.02  # kg·m² at the output: link + transmission, rough
    friction: float = 0.05  # N·m·s/rad at the output
    q_r: float = 0.0
    dq_r: float = 0.0
    tau_r: float = 0.0
    frozen: bool = False  # hold q_r, dq_r (tests set exact states)
    faults: Faults = field(default_factory=Faults)
    commands: int = 0
    replies: int = 0
    dropped: int = 0
    corrupted: int = 0
    shortened: int = 0
    last_command: dict[str, Any] = field(default_factory=dict)
    _last_t: float = 0.0
    _cmd: MotorCommand | None = None

    def _torque(self, cmd: MotorCommand) -> float:
        if cmd.mode != MODE_FOC:
            return 0.0
        t = (cmd.tau + KP_FACTOR * cmd.kp * (cmd.q - self.q_r)
             + cmd.kd / KD_FACTOR * (cmd.dq - self.dq_r))
        lim = self.peak_torque / self.gear
        return max(-lim, min(lim, t))

    def advance(self, now: float) -> None:
        """Integrate the last command from the last update to `now` (semi-implicit Euler,
        0.2 ms steps: stiff enough for K_P at its maximum with this inertia)."""
        dt_total = min(now - self._last_t, 0.05) if self._last_t else 0.0
        self._last_t = now
        if self._cmd is None or self.frozen or dt_total <= 0.0:
            if self._cmd is not None:
                self.tau_r = self._torque(self._cmd)
            return
        g = self.gear
        inertia_out = self.rotor_inertia * g * g + self.load_inertia
        steps = max(1, int(dt_total / 2e-4 + 0.999))
        dt = dt_total / steps
        for _ in range(steps):
            self.tau_r = self._torque(self._cmd)
            tau_out = self.tau_r * g - self.friction * self.dq_r / g
            self.dq_r += g * tau_out / inertia_out * dt
            self.q_r += self.dq_r * dt

    def handle(self, cmd: MotorCommand, now: float) -> bytes | None:
        """The reply to one command (None: no reply), with the injected faults."""
        f = self.faults
        if f.disconnected:
            return None
        self.commands += 1
        self.last_command = {"mode": cmd.mode, "tau": cmd.tau, "dq": cmd.dq, "q": cmd.q,
                             "kp": cmd.kp, "kd": cmd.kd}
        self.advance(now)
        self._cmd = cmd
        self.tau_r = self._torque(cmd)
        if f.drop_every and self.commands % f.drop_every == 0:
            self.dropped += 1
            return None
        temp = 95 if f.overheat and f.temperature < 95 else f.temperature
        reply = MotorFeedback.build(self.motor_id, mode=cmd.mode, temperature=temp,
                                    error=MERROR_OVERHEAT if f.overheat else 0,
                                    tau=self.tau_r, dq=self.dq_r, q=self.q_r)
        self.replies += 1
        if f.crc_every and self.replies % f.crc_every == 0:
            self.corrupted += 1
            reply = reply[:-1] + bytes((reply[-1] ^ 0x5A,))
        elif f.short_every and self.replies % f.short_every == 0:
            self.shortened += 1
            reply = reply[:SHORT_REPLY]
        return reply

    def snapshot(self) -> dict[str, Any]:
        return {"commands": self.commands, "replies": self.replies, "dropped": self.dropped,
                "corrupted": self.corrupted, "shortened": self.shortened,
                "last_command": self.last_command, "q_r": self.q_r, "dq_r": self.dq_r,
                "tau_r": self.tau_r, "frozen": self.frozen}


class EmulatedBus:
    """The motors of one bus behind one transport, served by one thread."""

    def __init__(self, config: BusConfig, transport: Transport,
                 motors: dict[int, EmulatedMotor]) -> None:
        self.config = config
        self.transport = transport
        self.motors = motors
        self.bad_commands = 0
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True,
                                       name=f"a1-emu-{config.name}")

    def _run(self) -> None:
        tr = self.transport
        while not self._stop.is_set():
            try:
                frame = tr.receive(COMMAND_SIZE, 0.1)
            except TransportError:
                if self._stop.wait(0.05):
                    return
                continue
            if not frame:
                continue
            try:
                cmd = MotorCommand.unpack(frame)
            except A1ProtocolError:
                self.bad_commands += 1
                continue
            if cmd.motor_id == BROADCAST_ID:
                continue  # broadcast: no reply
            motor = self.motors.get(cmd.motor_id)
            if motor is None:
                continue  # nobody with that id on this line
            with self.lock:
                reply = motor.handle(cmd, time.monotonic())
                delay = motor.faults.delay_s
            if reply is None:
                continue
            if delay > 0.0:
                time.sleep(delay)
            try:
                tr.send(reply)
            except (TransportError, OSError):
                pass

    def stop(self) -> None:
        self._stop.set()


class Emulator:
    """All buses of a bus map: ptys for serial buses, python-can for CAN buses."""

    def __init__(self, busmap: BusMap, state_file: str | None = None,
                 control_file: str | None = None, frozen: bool = False) -> None:
        spec = load_robot()
        self.busmap = busmap
        self.state_file = state_file
        self.control_file = control_file
        self.control_seq = -1
        self.ports: dict[str, str] = {}
        self._fds: list[int] = []
        self.buses: list[EmulatedBus] = []
        for bus in busmap.buses:
            motors = {m.id: EmulatedMotor(m.id, spec.a1.gear_ratio, spec.a1.rotor_inertia_kgm2,
                                          spec.a1.peak_torque_nm, frozen=frozen)
                      for m in bus.motors}
            transport: Transport
            if bus.transport == "serial":
                master, slave = os.openpty()
                tty.setraw(slave)  # no echo, no line discipline before the host opens it
                self._fds += [master, slave]
                self.ports[bus.name] = os.ttyname(slave)
                transport = FdTransport(master)
            else:  # the bridge's side of the tunnel: ids swapped
                transport = CanTransport(bus.interface, bus.channel, tx_id=bus.rx_id,
                                         rx_id=bus.tx_id, fd=bus.fd)
            self.buses.append(EmulatedBus(bus, transport, motors))
        self._stop = threading.Event()
        self._io = threading.Thread(target=self._files, daemon=True, name="a1-emu-files")

    def host_bus_map(self) -> BusMap:
        """The bus map a host uses to reach this emulator (serial ports -> the ptys)."""
        return self.busmap.with_ports(self.ports)

    def motor(self, key: str) -> EmulatedMotor:
        name, mid = key.rsplit("/", 1)
        bus = next(b for b in self.buses if b.config.name == name)
        return bus.motors[int(mid)]

    def start(self) -> Emulator:
        for b in self.buses:
            b.thread.start()
        self._io.start()
        return self

    def apply_control(self, control: dict[str, Any]) -> None:
        """Set the faults (and optionally frozen states) of every motor."""
        entries = control.get("motors", {}) if isinstance(control, dict) else {}
        for b in self.buses:
            for mid, m in b.motors.items():
                e = entries.get(f"{b.config.name}/{mid}", {})
                with b.lock:
                    m.faults = Faults(**{k: v for k, v in e.items()
                                         if k in Faults.__dataclass_fields__})
                    if "frozen" in e:
                        m.frozen = bool(e["frozen"])
                    if "q_r" in e:
                        m.q_r = float(e["q_r"])
                    if "dq_r" in e:
                        m.dq_r = float(e["dq_r"])
        self.control_seq = int(control.get("seq", self.control_seq + 1))

    def state(self) -> dict[str, Any]:
        motors = {}
        for b in self.buses:
            with b.lock:
                for mid, m in b.motors.items():
                    motors[f"{b.config.name}/{mid}"] = m.snapshot()
        return {"control_seq": self.control_seq, "ports": self.ports,
                "bad_commands": sum(b.bad_commands for b in self.buses), "motors": motors}

    def _files(self) -> None:
        while not self._stop.wait(0.02):
            if self.control_file:
                # Re-read every tick (mtime is too coarse for quick successive writes) and
                # apply when its seq changes.
                try:
                    control = json.loads(Path(self.control_file).read_text())
                    if int(control.get("seq", -1)) != self.control_seq:
                        self.apply_control(control)
                except (OSError, ValueError, TypeError, AttributeError):
                    pass  # absent or half-written: try again next tick
            if self.state_file:
                tmp = f"{self.state_file}.tmp"
                Path(tmp).write_text(json.dumps(self.state()))
                os.replace(tmp, self.state_file)

    def stop(self) -> None:
        self._stop.set()
        for b in self.buses:
            b.stop()
        for b in self.buses:
            b.thread.join(timeout=1.0)
            if isinstance(b.transport, CanTransport):
                b.transport.close()
        for fd in self._fds:
            try:
                os.close(fd)
            except OSError:
                pass


def main(argv: list[str] | None = None) -> int:
    """`ros2 run wow_orin_hw a1_emulator`: emulate every motor of a bus map."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bus-config", default=None, help="bus map YAML (default: the shipped one)")
    ap.add_argument("--write-bus-config", default=None,
                    help="write the bus map a host should use (serial ports -> ptys) here")
    ap.add_argument("--state-file", default=None, help="JSON state written every 20 ms")
    ap.add_argument("--control-file", default=None, help="JSON faults, re-read on change")
    ap.add_argument("--frozen", action="store_true", help="motors hold their state")
    args, _ros_args = ap.parse_known_args(argv)
    try:
        busmap = load_bus_map(args.bus_config)
        emu = Emulator(busmap, args.state_file, args.control_file, args.frozen)
    except (ValueError, OSError) as e:
        print(f"a1_emulator: {e}", flush=True)
        return 2
    if args.write_bus_config:
        tmp = f"{args.write_bus_config}.tmp"
        emu.host_bus_map().dump(tmp)
        os.replace(tmp, args.write_bus_config)
    emu.start()
    print(json.dumps({"a1_emulator": "ready", "ports": emu.ports}), flush=True)
    done = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    signal.signal(signal.SIGINT, lambda *_: done.set())
    while not done.wait(0.5):
        pass
    emu.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
