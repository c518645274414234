"""imu_node's parameters, declared once (`IMU_PARAMETERS`: its `--help`, its declaration,
its answer to a run-time change) and gathered into one typed, validated value (`ImuParams`,
with the checks that join two parameters), and the VN-100's datasheet figures.

Every bound is checked before the port opens, so a bad value is one line naming the
parameter and exit code 2 (`ParameterError`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from wow_orin_hw.vn100_protocol import COMMON_FIELDS, FIELD_SIZES, FIELDS, IMU_RATE_HZ
from wow_orin_runtime.lifecycle import ParameterError
from wow_orin_runtime.parameters import Param, ParameterTable, short

BAUDS = (9600, 19200, 38400, 57600, 115200, 128000, 230400, 460800, 921600)  # the VN-100's
MAX_LATENCY_S = 0.1
MAX_STALE_S = 1.0
MAX_DIAGNOSTICS_RATE_HZ = 100.0
WIRE_MARGIN = 0.9  # the output may fill at most this share of the line
BITS_PER_BYTE = 10  # 8N1
G = 9.80665

# VN-100 datasheet figures (VectorNav, VN-100 IMU/AHRS): gyro noise density 0.0035 °/s/√Hz
# over its 256 Hz bandwidth, accelerometer 0.14 mg/√Hz over 260 Hz, attitude 1.0° RMS
# pitch/roll (dynamic) and 2.0° RMS magnetic heading. Per-sample variance = density² ×
# bandwidth (white noise), in the published units.
GYRO_VARIANCE = (math.radians(0.0035) ** 2) * 256.0  # (rad/s)²
ACCEL_VARIANCE = (0.14e-3 * G) ** 2 * 260.0  # (m/s²)²
ROLL_PITCH_VARIANCE = math.radians(1.0) ** 2  # rad²
YAW_VARIANCE = math.radians(2.0) ** 2  # rad²


def packet_bytes(fields: tuple[str, ...] = COMMON_FIELDS) -> int:
    """Bytes of one binary packet carrying `fields` (all in group 1): sync, group byte,
    one field mask, payload, CRC."""
    return 1 + 1 + 2 + sum(FIELD_SIZES[FIELDS[f][0] - 1][FIELDS[f][1]] for f in fields) + 2


@dataclass(frozen=True)
class ImuParams:
    """imu_node's parameters (names, defaults, bounds and meaning: `IMU_PARAMETERS`)."""

    port: str = "/dev/ttyUSB3"  # the shipped bus map has the A1 buses on ttyUSB0..2
    baud: int = 921600
    rate_hz: float = 200.0
    configure: bool = True
    mounting_rpy: tuple[float, ...] = (math.pi, 0.0, 0.0)
    latency_s: float = 0.0
    stale_timeout_s: float = 0.05
    diagnostics_rate_hz: float = 5.0

    @property
    def rate_divisor(self) -> int:
        return round(IMU_RATE_HZ / self.rate_hz)

    def wire_time_s(self, nbytes: int) -> float:
        return nbytes * BITS_PER_BYTE / self.baud

    def sample_stamp_ns(self, received_ns: int, size: int, bytes_after: int) -> int:
        """When a packet of `size` bytes, read at `received_ns` with `bytes_after` bytes that
        arrived after it, was sampled: its first byte left the device wire time before its
        last byte (and those after it) arrived, and `latency_s` after the sample."""
        delay = self.wire_time_s(size + bytes_after) + self.latency_s
        return max(0, received_ns - round(delay * 1e9))

    def check(self) -> ImuParams:
        """Raise ParameterError (one line, naming the parameter) unless every value is usable."""
        if not self.port:
            raise ParameterError("parameter 'port' must name the serial device, e.g. /dev/ttyUSB3")
        if self.baud not in BAUDS:
            raise ParameterError(f"parameter 'baud' must be one of {', '.join(map(str, BAUDS))} "
                                 f"(the VN-100's rates), got {short(self.baud)}")
        r = self.rate_hz
        if not (math.isfinite(r) and 0 < r <= IMU_RATE_HZ
                and abs(IMU_RATE_HZ / r - round(IMU_RATE_HZ / r)) < 1e-9):
            raise ParameterError(f"parameter 'rate_hz' must divide the {IMU_RATE_HZ:g} Hz IMU rate "
                                 f"(800, 400, 200, 160, 100, 80, 50, ...), got {short(r)}")
        load = r * self.wire_time_s(packet_bytes())
        if load > WIRE_MARGIN:
            raise ParameterError(f"parameter 'rate_hz': {r:g} Hz of {packet_bytes()}-byte packets "
                                 f"needs {100 * load:.0f} % of {self.baud} baud (at most "
                                 f"{100 * WIRE_MARGIN:.0f} %): raise 'baud' or lower 'rate_hz'")
        if len(self.mounting_rpy) != 3 or not all(math.isfinite(a) for a in self.mounting_rpy):
            raise ParameterError("parameter 'mounting_rpy' must be 3 finite angles (roll, pitch, "
                                 f"yaw of the device axes in imu_link, rad), got {short(list(self.mounting_rpy))}")
        for name, lo, hi, lo_open in (("latency_s", 0.0, MAX_LATENCY_S, False),
                                      ("stale_timeout_s", 2.0 / r, MAX_STALE_S, False),
                                      ("diagnostics_rate_hz", 0.0, MAX_DIAGNOSTICS_RATE_HZ, False)):
            v = getattr(self, name)
            if not (math.isfinite(v) and (v > lo if lo_open else v >= lo) and v <= hi):
                raise ParameterError(f"parameter {name!r} must be in [{lo:g}, {hi:g}], got {short(v)}")
        return self


_D = ImuParams()
IMU_PARAMETERS = ParameterTable([
    Param("port", _D.port, str, "the VN-100's serial device (the shipped bus map has the A1 buses on ttyUSB0..2)"),
    Param("baud", _D.baud, int, "the rate the device is set to (factory 115200), baud", lo=BAUDS[0], hi=BAUDS[-1],
          bounds=f"one of {', '.join(map(str, BAUDS))}; rate_hz packets fill at most "
                 f"{100 * WIRE_MARGIN:.0f} % of the line"),
    Param("rate_hz", _D.rate_hz, float, "binary output rate (register 75's divisor of the 800 Hz IMU rate), Hz",
          lo=0.0, lo_open=True, hi=IMU_RATE_HZ, bounds="800 / n"),
    Param("configure", _D.configure, bool, "write registers 6 and 75 (binary output 1) at start; false leaves "
          "the device's saved configuration alone"),
    Param("mounting_rpy", list(_D.mounting_rpy), list, "the device axes in imu_link (URDF roll, pitch, yaw), rad",
          bounds="3 finite angles"),
    Param("latency_s", _D.latency_s, float, "device latency from sample to first byte, subtracted from the stamp, s",
          lo=0.0, hi=MAX_LATENCY_S),
    Param("stale_timeout_s", _D.stale_timeout_s, float, "no valid sample this long: /diagnostics ERROR stale, s",
          lo=0.0, lo_open=True, hi=MAX_STALE_S, bounds="at least 2 / rate_hz"),
    Param("diagnostics_rate_hz", _D.diagnostics_rate_hz, float, "/diagnostics rate, Hz (0: none)", lo=0.0,
          hi=MAX_DIAGNOSTICS_RATE_HZ),
], read_only_reason="the port is opened, the device configured and the frame set with them at start",
   refuse_undeclared=True)  # a misspelt mounting_rpy would hand the policy a wrong frame
