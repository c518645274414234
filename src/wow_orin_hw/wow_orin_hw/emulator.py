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
"disconnected": false, "q_r": 1.0, "dq_r": 0.0, "frozen": true, "powerup_turns": 0}}}.
`q_r` is the rotor's angle; the encoder (what the firmware's PD law and the replies use)
reads q_r + 2π·powerup_turns, the whole turns an A1 miscounts at power-up (its encoder is
absolute over one rotor turn only). Each command kept in the history also records the
encoder angle it met (`at_q_r`) and the PD torque it commanded there before the firmware's
clamp (`pd_tau_r`, rotor N·m), its number `n`, its time `t` (steady clock) and whether a
fault was in effect (`faulted`), so a test can check every packet's torque and count from
the packet a fault first met. It is re-read when
its `seq` changes; a motor not listed has no faults. `seq` is echoed as `control_seq` in the
state once applied. A control file that cannot be used (not JSON, a wrong type, a NaN, an
unknown field or motor) changes nothing: the previous faults stay, the error is reported
once on stderr and kept in the state as `control_error`, and every bus keeps answering.
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import os
import signal
import sys
import threading
import time
import tty
from collections.abc import Mapping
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
from wow_orin_runtime.argtypes import short

SHORT_REPLY = 67  # the field failure of docs/a1_protocol.md#behaviour-worth-knowing
HISTORY = 64  # commands per motor kept in the state (tests read every packet of a ramp)
MAX_CONTROL_BYTES = 1 << 20
MAX_DELAY_S = 1.0
MAX_Q_R = 1e5  # rad at the rotor (the reply's position field spans about +-8e5)
MAX_DQ_R = 250.0  # rad/s at the rotor (the speed field spans +-256)
MAX_TURNS = 10_000  # powerup_turns: within the position field's +-8e5 rad



class ControlError(ValueError):
    """A control file that cannot be applied (the message names the field)."""


def _report(what: str) -> None:
    print(f"a1_emulator: {what}", file=sys.stderr, flush=True)


@dataclass
class Faults:
    drop_every: int = 0  # every n-th command gets no reply (1: none answered)
    crc_every: int = 0  # every n-th reply with a corrupted CRC
    short_every: int = 0  # every n-th reply cut to 67 bytes
    delay_s: float = 0.0  # every reply this late
    overheat: bool = False  # MError 4 and 95 °C
    temperature: int = 30
    disconnected: bool = False  # hears nothing, answers nothing


NO_FAULTS = Faults()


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
    powerup_turns: int = 0  # the encoder reads q_r + 2π·powerup_turns
    faults: Faults = field(default_factory=Faults)
    commands: int = 0
    replies: int = 0
    dropped: int = 0
    corrupted: int = 0
    shortened: int = 0
    last_command: dict[str, Any] = field(default_factory=dict)
    first_stiff: dict[str, Any] | None = None  # the first FOC command with K_P > 0
    history: collections.deque = field(default_factory=lambda: collections.deque(maxlen=HISTORY))
    _last_t: float = 0.0
    _cmd: MotorCommand | None = None

    def encoder(self) -> float:
        return self.q_r + 2.0 * math.pi * self.powerup_turns

    def _pd(self, cmd: MotorCommand) -> float:
        """The firmware's PD law at the rotor, before its clamp."""
        if cmd.mode != MODE_FOC:
            return 0.0
        return (cmd.tau + KP_FACTOR * cmd.kp * (cmd.q - self.encoder())
                + cmd.kd / KD_FACTOR * (cmd.dq - self.dq_r))

    def _torque(self, cmd: MotorCommand) -> float:
        lim = self.peak_torque / self.gear
        return max(-lim, min(lim, self._pd(cmd)))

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
                             "kp": cmd.kp, "kd": cmd.kd, "n": self.commands, "t": now,
                             "faulted": f != NO_FAULTS}
        self.history.append(self.last_command)
        if self.first_stiff is None and cmd.mode == MODE_FOC and cmd.kp > 0.0:
            self.first_stiff = self.last_command
        self.advance(now)
        self._cmd = cmd
        self.tau_r = self._torque(cmd)
        self.last_command["at_q_r"] = self.encoder()
        self.last_command["pd_tau_r"] = self._pd(cmd)
        if f.drop_every and self.commands % f.drop_every == 0:
            self.dropped += 1
            return None
        temp = 95 if f.overheat and f.temperature < 95 else f.temperature
        reply = MotorFeedback.build(self.motor_id, mode=cmd.mode, temperature=temp,
                                    error=MERROR_OVERHEAT if f.overheat else 0,
                                    tau=self.tau_r, dq=self.dq_r, q=self.encoder())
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
                "last_command": self.last_command, "first_stiff": self.first_stiff,
                "history": list(self.history), "q_r": self.q_r, "dq_r": self.dq_r,
                "tau_r": self.tau_r, "frozen": self.frozen, "powerup_turns": self.powerup_turns}


def _number(v: Any, where: str, lo: float, hi: float, integer: bool = False) -> Any:
    if isinstance(v, bool) or not isinstance(v, int if integer else int | float):
        raise ControlError(f"{where}: expected {'an integer' if integer else 'a number'}, "
                           f"got {short(v)}")
    if not (math.isfinite(v) and lo <= v <= hi):
        raise ControlError(f"{where}: must be a finite value in [{lo:g}, {hi:g}], got {short(v)}")
    return v if integer else float(v)


class EmulatedBus:
    """The motors of one bus behind one transport, served by one thread."""

    def __init__(self, config: BusConfig, transport: Transport,
                 motors: dict[int, EmulatedMotor]) -> None:
        self.config = config
        self.transport = transport
        self.motors = motors
        self.bad_commands = 0
        self.errors = 0  # exceptions while answering (reported once, the thread goes on)
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True,
                                       name=f"a1-emu-{config.name}")

    def _run(self) -> None:
        """Serve the line until stopped; an error in one exchange is counted, reported
        once, and the next command is served as usual (a bus thread must never die)."""
        while not self._stop.is_set():
            try:
                self._serve_one()
            except Exception as e:  # noqa: BLE001
                self.errors += 1
                if self.errors == 1:
                    _report(f"bus {self.config.name}: error while answering "
                            f"({type(e).__name__}: {short(str(e))}); still serving")

    def _serve_one(self) -> None:
        tr = self.transport
        try:
            frame = tr.receive(COMMAND_SIZE, 0.1)
        except TransportError:
            self._stop.wait(0.05)
            return
        if not frame:
            return
        try:
            cmd = MotorCommand.unpack(frame)
        except A1ProtocolError:
            self.bad_commands += 1
            return
        if cmd.motor_id == BROADCAST_ID:
            return  # broadcast: no reply
        motor = self.motors.get(cmd.motor_id)
        if motor is None:
            return  # nobody with that id on this line
        with self.lock:
            reply = motor.handle(cmd, time.monotonic())
            delay = motor.faults.delay_s
        if reply is None:
            return
        if delay > 0.0:
            self._stop.wait(delay)
        try:
            tr.send(reply)
        except (TransportError, OSError):
            pass

    def stop(self) -> None:
        self._stop.set()


class Emulator:
    """All buses of a bus map: ptys for serial buses, python-can for CAN buses.

    `motors` (keyed "bus/id") replaces the rotor model of those motors, e.g. with motors
    whose state comes from a simulated plant (wow_orin_hil); the others get the built-in one."""

    def __init__(self, busmap: BusMap, state_file: str | None = None,
                 control_file: str | None = None, frozen: bool = False,
                 motors: Mapping[str, EmulatedMotor] | None = None) -> None:
        spec = load_robot()
        assert spec.a1 is not None, "a robot driven by A1 motors"
        self.busmap = busmap
        self.state_file = state_file
        self.control_file = control_file
        self.control_seq = -1
        self.control_error = ""  # why the current control file was not applied ("" if it was)
        self.file_error = ""
        self.ports: dict[str, str] = {}
        self._fds: list[int] = []
        self.buses: list[EmulatedBus] = []
        for bus in busmap.buses:
            given = motors or {}
            on_bus = {m.id: given.get(f"{bus.name}/{m.id}") or EmulatedMotor(
                m.id, spec.a1.gear_ratio, spec.a1.rotor_inertia_kgm2, spec.a1.peak_torque_nm,
                frozen=frozen) for m in bus.motors}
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
            self.buses.append(EmulatedBus(bus, transport, on_bus))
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
        if self.control_file:
            self.read_control()  # the faults and states a host meets on its first exchange
        for b in self.buses:
            b.thread.start()
        self._io.start()
        return self

    def unplug(self, bus_name: str) -> None:
        """A lost bus (an unplugged adapter): its motors stop answering and the host's
        port fails with I/O errors (the pty's master side closes)."""
        bus = next(b for b in self.buses if b.config.name == bus_name)
        bus.stop()
        bus.thread.join(timeout=1.0)
        if isinstance(bus.transport, FdTransport):
            fd = bus.transport.fileno()
            self._fds.remove(fd)
            os.close(fd)

    def parse_control(self, control: Any) -> tuple[int, dict[str, tuple[Faults, dict[str, Any]]]]:
        """Check a whole control document before anything is applied: (seq, per motor key
        its faults and state overrides). Raises ControlError naming the bad field."""
        if not isinstance(control, dict):
            raise ControlError("expected a JSON object")
        unknown = set(control) - {"seq", "motors"}
        if unknown:
            raise ControlError(f"unknown field(s) {short(sorted(map(str, unknown)))}")
        seq = control.get("seq", self.control_seq + 1)
        if not isinstance(seq, int) or isinstance(seq, bool):
            raise ControlError(f"seq: expected an integer, got {short(seq)}")
        entries = control.get("motors", {})
        if not isinstance(entries, dict):
            raise ControlError("motors: expected an object of motor keys such as 'bus0/1'")
        keys = {f"{b.config.name}/{mid}" for b in self.buses for mid in b.motors}
        out: dict[str, tuple[Faults, dict[str, Any]]] = {}
        for key, e in entries.items():
            if key not in keys:
                raise ControlError(f"motors: {short(key)} is not a motor of this bus map")
            if not isinstance(e, dict):
                raise ControlError(f"motors.{key}: expected an object")
            faults: dict[str, Any] = {}
            state: dict[str, Any] = {}
            for k, v in e.items():
                where = f"motors.{key}.{short(k)}"
                if k in ("drop_every", "crc_every", "short_every"):
                    faults[k] = _number(v, where, 0, 1_000_000, integer=True)
                elif k == "delay_s":
                    faults[k] = _number(v, where, 0.0, MAX_DELAY_S)
                elif k == "temperature":
                    faults[k] = int(_number(v, where, -128, 127))
                elif k in ("overheat", "disconnected", "frozen"):
                    if not isinstance(v, bool):
                        raise ControlError(f"{where}: expected true or false, got {short(v)}")
                    (state if k == "frozen" else faults)[k] = v
                elif k == "powerup_turns":
                    state[k] = _number(v, where, -MAX_TURNS, MAX_TURNS, integer=True)
                elif k == "q_r":
                    state[k] = _number(v, where, -MAX_Q_R, MAX_Q_R)
                elif k == "dq_r":
                    state[k] = _number(v, where, -MAX_DQ_R, MAX_DQ_R)
                else:
                    raise ControlError(f"{where}: unknown field")
            out[key] = (Faults(**faults), state)
        return seq, out

    def bus_of(self, motor: str) -> EmulatedBus:
        """The bus of a motor named "bus/id", as in the control file."""
        name = motor.split("/")[0]
        return next(b for b in self.buses if b.config.name == name)

    def apply_control(self, control: Any) -> None:
        """Set the faults (and optionally frozen states) of every motor, all or nothing."""
        seq, parsed = self.parse_control(control)
        for b in self.buses:
            for mid, m in b.motors.items():
                faults, state = parsed.get(f"{b.config.name}/{mid}", (Faults(), {}))
                with b.lock:
                    m.faults = faults
                    for k, v in state.items():
                        setattr(m, k, v)
        self.control_seq = seq

    def state(self) -> dict[str, Any]:
        motors = {}
        for b in self.buses:
            with b.lock:
                for mid, m in b.motors.items():
                    motors[f"{b.config.name}/{mid}"] = m.snapshot()
        return {"control_seq": self.control_seq, "control_error": self.control_error,
                "ports": self.ports, "bad_commands": sum(b.bad_commands for b in self.buses),
                "errors": sum(b.errors for b in self.buses), "motors": motors}

    def read_control(self) -> None:
        """Apply the control file if its seq changed; a file that cannot be used is
        reported once (until it changes into another error or a good file)."""
        assert self.control_file is not None  # called only with a control file
        try:
            with open(self.control_file, "rb") as f:
                text = f.read(MAX_CONTROL_BYTES + 1)
        except FileNotFoundError:
            return  # not written yet
        except OSError as e:
            return self._control_failed(f"cannot read: {e.strerror or type(e).__name__}")
        try:
            if len(text) > MAX_CONTROL_BYTES:
                raise ControlError(f"larger than {MAX_CONTROL_BYTES} bytes")
            try:
                control = json.loads(text)
            except (ValueError, RecursionError) as e:
                raise ControlError(f"not valid JSON ({short(str(e))})") from None
            if isinstance(control, dict) and control.get("seq") == self.control_seq \
                    and not self.control_error:
                return  # applied already
            self.apply_control(control)
        except ControlError as e:
            return self._control_failed(str(e))
        self.control_error = ""

    def _control_failed(self, why: str) -> None:
        if why != self.control_error:
            _report(f"control file {self.control_file}: {why}; previous faults kept")
        self.control_error = why

    def write_state(self) -> None:
        assert self.state_file is not None  # called only with a state file
        tmp = f"{self.state_file}.tmp"
        try:
            Path(tmp).write_text(json.dumps(self.state()))
            os.replace(tmp, self.state_file)
        except (OSError, ValueError) as e:
            why = f"state file {self.state_file}: {type(e).__name__}: {short(str(e))}"
            if why != self.file_error:
                _report(why)
            self.file_error = why

    def _files(self) -> None:
        while not self._stop.wait(0.02):
            # Re-read every tick (mtime is too coarse for quick successive writes).
            if self.control_file:
                self.read_control()
            if self.state_file:
                self.write_state()

    def stop(self) -> None:
        self._stop.set()
        for b in self.buses:
            b.stop()
        for b in self.buses:
            if b.thread.is_alive():
                b.thread.join(timeout=1.0)
        if self._io.is_alive():
            self._io.join(timeout=1.0)
        if self.state_file:
            self.write_state()  # the last packets, for whoever reads the state after the host
            if isinstance(b.transport, CanTransport):
                b.transport.close()
        for fd in self._fds:
            try:
                os.close(fd)
            except OSError:
                pass


def main(argv: list[str] | None = None) -> int:
    """`ros2 run wow_orin_hw a1_emulator`: emulate every motor of a bus map."""
    done = threading.Event()  # a signal from here on ends the emulator cleanly
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    signal.signal(signal.SIGINT, lambda *_: done.set())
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
        _report(f"error: {e}")
        return 2
    if args.write_bus_config:
        tmp = f"{args.write_bus_config}.tmp"
        try:
            emu.host_bus_map().dump(tmp)
            os.replace(tmp, args.write_bus_config)
        except OSError as e:
            _report(f"error: --write-bus-config {args.write_bus_config}: {e.strerror or e}")
            emu.stop()
            return 2
    emu.start()
    print(json.dumps({"a1_emulator": "ready", "ports": emu.ports}), flush=True)
    while not done.wait(0.5):
        pass
    emu.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
