"""A VectorNav VN-100 on a pseudo-terminal: binary packets from a physical state.

The state is the motion of the robot's `imu_link` in the East-North-Up world, sensor-agnostic:
its orientation (w x y z), its angular velocity and its specific force a - g (world axes;
at rest (0, 0, +9.81)). The emulated device turns that into what a VN-100 mounted at
`mounting_rpy` reports, written here from the device's side (its North-East-Down attitude,
scalar-last quaternion, body-frame rate and acceleration), with optional noise and bias,
at `rate_hz` (changed by a `$VNWRG,75` command from the host, as the device does).

Modes: `stream` (packets), `silent` (nothing), `garbage` (random bytes at the same byte
rate) and `corrupt` (packets with one byte flipped, so every CRC fails). ASCII commands
from the host are recorded (`commands`) and echoed, as the device answers a register write.

    vn100_emulator --link /tmp/vn100 [--rate 200] [--mounting-rpy 3.14159 0 0] [--control-file F]

The control file (JSON, re-read when its `seq` changes): {"seq": 1, "mode": "stream",
"state": {"orientation_wxyz": [...], "angular_velocity_world": [...],
"specific_force_world": [...]}, "noise": {"gyro_std": 0.001, ...}}.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import select
import signal
import sys
import threading
import time
import tty
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from wow_orin_hw.imu_frames import matrix_quat, quat_matrix, rpy_matrix
from wow_orin_hw.imu_params import G
from wow_orin_hw.vn100_protocol import IMU_RATE_HZ, PacketReader, ascii_message, encode_binary

MODES = ("stream", "silent", "garbage", "corrupt")
# The NED axes written in the ENU world (north = world y, east = world x, down = -z): the
# rows of R_ned_enu. Kept here, apart from the driver's constant, so a wrong frame in one
# does not cancel in the other.
NORTH, EAST, DOWN = (0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, -1.0)
R_NED_ENU = np.array([NORTH, EAST, DOWN])


@dataclass(frozen=True)
class PhysicalState:
    orientation_wxyz: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0)  # imu_link in the ENU world
    angular_velocity_world: tuple[float, ...] = (0.0, 0.0, 0.0)  # rad/s
    specific_force_world: tuple[float, ...] = (0.0, 0.0, G)  # a - g, m/s²


@dataclass(frozen=True)
class Noise:
    gyro_std: float = 0.0  # rad/s, white, per axis
    accel_std: float = 0.0  # m/s²
    attitude_std: float = 0.0  # rad, a random small rotation of the reported attitude
    gyro_bias: tuple[float, ...] = (0.0, 0.0, 0.0)  # device axes
    accel_bias: tuple[float, ...] = (0.0, 0.0, 0.0)
    seed: int = 0


def _small_rotation(v: np.ndarray) -> np.ndarray:
    """exp([v]x) (Rodrigues)."""
    a = float(np.linalg.norm(v))
    if a < 1e-12:
        return np.eye(3)
    k = v / a
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(a) * kx + (1 - math.cos(a)) * kx @ kx


@dataclass
class Vn100Emulator:
    mounting_rpy: tuple[float, ...] = (math.pi, 0.0, 0.0)
    rate_hz: float = 200.0
    noise: Noise = field(default_factory=Noise)
    state: PhysicalState = field(default_factory=PhysicalState)
    mode: str = "stream"
    commands: list[list[str]] = field(default_factory=list)
    sent: int = 0
    dropped: int = 0
    path: str = ""

    def __post_init__(self) -> None:
        self._rng = np.random.default_rng(self.noise.seed)
        self._t0 = time.monotonic()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._fds: tuple[int, int] | None = None
        self._reader = PacketReader()

    # --- what the device reports -------------------------------------------------------
    def readings(self, state: PhysicalState) -> dict[str, tuple[float, ...]]:
        """The device's fields for `state`: attitude w.r.t. NED (scalar last), body rate,
        body specific force, noise and bias included."""
        r_link_dev = rpy_matrix(*self.mounting_rpy)
        r_ned_dev = R_NED_ENU @ quat_matrix(*state.orientation_wxyz) @ r_link_dev
        rate = r_ned_dev.T @ (R_NED_ENU @ np.asarray(state.angular_velocity_world, dtype=np.float64))
        accel = r_ned_dev.T @ (R_NED_ENU @ np.asarray(state.specific_force_world, dtype=np.float64))
        n, rng = self.noise, self._rng
        if n.attitude_std > 0:
            r_ned_dev = r_ned_dev @ _small_rotation(rng.normal(0.0, n.attitude_std, 3))
        rate = rate + np.asarray(n.gyro_bias) + (rng.normal(0.0, n.gyro_std, 3) if n.gyro_std > 0 else 0.0)
        accel = accel + np.asarray(n.accel_bias) + (rng.normal(0.0, n.accel_std, 3) if n.accel_std > 0 else 0.0)
        w, x, y, z = matrix_quat(r_ned_dev)
        return {"quaternion_xyzw": (x, y, z, w), "angular_rate": tuple(float(v) for v in rate),
                "accel": tuple(float(v) for v in accel)}

    def packet(self, state: PhysicalState, t_ns: int) -> bytes:
        return encode_binary({"time_startup_ns": t_ns, **self.readings(state)})

    # --- the pty -----------------------------------------------------------------------
    def start(self) -> Vn100Emulator:
        master, slave = os.openpty()
        tty.setraw(slave)  # no echo, no line discipline before the host opens it
        os.set_blocking(master, False)
        self._fds = (master, slave)
        self.path = os.ttyname(slave)
        self._thread = threading.Thread(target=self._run, name="vn100_emulator", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        if self._fds is not None:
            for fd in self._fds:
                try:
                    os.close(fd)
                except OSError:
                    pass
            self._fds = None

    def _run(self) -> None:
        master = self._fds[0]  # type: ignore[index]
        due = time.monotonic()
        while not self._stop.is_set():
            wait = max(0.0, due - time.monotonic())
            readable, _, _ = select.select([master], [], [], wait)
            if readable:
                self._on_host_bytes(master)
            now = time.monotonic()
            if now < due:
                continue
            due = max(due + 1.0 / self.rate_hz, now - 0.05)
            out = self._output(round((now - self._t0) * 1e9))
            if out:
                try:
                    os.write(master, out)
                    self.sent += 1
                except (BlockingIOError, InterruptedError):
                    self.dropped += 1
                except OSError:
                    return  # the pty is gone (stop)

    def _output(self, t_ns: int) -> bytes:
        mode = self.mode
        if mode == "silent":
            return b""
        pkt = self.packet(self.state, t_ns)
        if mode == "garbage":
            return self._rng.integers(0, 256, len(pkt), dtype=np.uint8).tobytes()
        if mode == "corrupt":
            b = bytearray(pkt)
            b[4 + int(self._rng.integers(0, len(b) - 6))] ^= 0x10
            return bytes(b)
        return pkt

    def _on_host_bytes(self, master: int) -> None:
        try:
            data = os.read(master, 4096)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self._stop.set()
            return
        for framed in self._reader.feed(data):
            if framed.ascii is None:
                continue
            self.commands.append(framed.ascii)
            parts = framed.ascii
            if parts[0] == "VNWRG" and len(parts) >= 4 and parts[1] == "75":
                try:
                    self.rate_hz = IMU_RATE_HZ / max(1, int(parts[3]))
                except ValueError:
                    pass
            try:
                os.write(master, ascii_message(",".join(parts)))  # the device echoes a write
            except OSError:
                pass


# --- the executable -------------------------------------------------------------------
def apply_control(emu: Vn100Emulator, raw: dict) -> None:
    """A control file's content, all or nothing (ValueError names the bad field)."""
    if not isinstance(raw, dict):
        raise ValueError("the control file must hold a JSON object")
    mode = raw.get("mode", emu.mode)
    if mode not in MODES:
        raise ValueError(f"mode {mode!r} is not one of {', '.join(MODES)}")
    state, noise = emu.state, emu.noise
    for key, cls in (("state", PhysicalState), ("noise", Noise)):
        given = raw.get(key, {})
        names = {f.name for f in fields(cls)}
        if not isinstance(given, dict):
            raise ValueError(f"{key} must be a JSON object")
        if set(given) - names:
            raise ValueError(f"{key}: unknown fields {sorted(set(given) - names)}")
        conv: dict[str, Any] = {
            k: (tuple(float(x) for x in v) if isinstance(v, list) else (int(v) if k == "seed" else float(v)))
            for k, v in given.items()}
        if not all(np.isfinite(np.ravel(v)).all() for v in conv.values()):
            raise ValueError(f"{key}: values must be finite")
        if key == "state":
            state = replace(state, **conv)
        else:
            noise = replace(noise, **conv)
    emu.mode, emu.state, emu.noise = mode, state, noise


def _watch(emu: Vn100Emulator, control: Path, stop: threading.Event) -> None:
    seq = None
    while not stop.wait(0.05):
        try:
            raw = json.loads(control.read_text())
        except (OSError, ValueError):
            continue
        if not isinstance(raw, dict) or raw.get("seq") == seq:
            continue
        seq = raw.get("seq")
        try:
            apply_control(emu, raw)
        except (ValueError, TypeError) as e:
            print(f"vn100_emulator: control file {control}: {e}; nothing changed", file=sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="vn100_emulator", description=__doc__.split("\n\n")[0])
    ap.add_argument("--link", required=True, help="symlink to create to the device's pty")
    ap.add_argument("--rate", type=float, default=200.0, help="output rate, Hz (until the host writes register 75)")
    ap.add_argument("--mounting-rpy", type=float, nargs=3, default=[math.pi, 0.0, 0.0])
    ap.add_argument("--control-file", default="", help="JSON mode/state/noise, re-read when its seq changes")
    args = ap.parse_args(argv)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    emu = Vn100Emulator(mounting_rpy=tuple(args.mounting_rpy), rate_hz=args.rate).start()
    link = Path(args.link)
    link.unlink(missing_ok=True)
    link.symlink_to(emu.path)
    print(f"vn100_emulator: {emu.path} -> {link}", flush=True)
    if args.control_file:
        threading.Thread(target=_watch, args=(emu, Path(args.control_file), stop), daemon=True).start()
    stop.wait()
    emu.stop()
    link.unlink(missing_ok=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
