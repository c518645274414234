"""`ros2 run wow_orin_hw imu_node`: the body IMU, a VectorNav VN-100 on a serial port.

Publishes `imu/data` (sensor_msgs/Imu, sensor-data QoS, frame `imu_link`) exactly as sim_node
does: the orientation of `imu_link` in a z-up world (w x y z), the angular velocity and the
specific force in `imu_link` axes (imu_frames.py has the conventions, the mounting and the
yaw). Each sample is stamped when its last byte was read, minus its time on the wire and the
stated `latency_s`, on the node clock (use_sim_time is honoured).

Only packets whose CRC checks are published. A stream that stops, or that carries only
garbage, publishes nothing: the policy's `sensor_timeout` then damps the robot, as on any
IMU silence, while `/diagnostics` (`wow_orin_hw: imu`) says stale or garbled and one
throttled log line repeats it. A lost port is reopened every second.
"""

from __future__ import annotations

import collections
import math
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import serial
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.time import Time
from sensor_msgs.msg import Imu

from wow_orin_description import load_robot
from wow_orin_hw.imu_frames import rotate_covariance, rpy_matrix, to_imu_link
from wow_orin_hw.imu_params import (
    ACCEL_VARIANCE,
    GYRO_VARIANCE,
    IMU_PARAMETERS,
    ROLL_PITCH_VARIANCE,
    YAW_VARIANCE,
    ImuParams,
)
from wow_orin_hw.params import clip
from wow_orin_hw.usage import IMU_USAGE
from wow_orin_hw.vn100_protocol import COMMON_FIELDS, FIELDS, PacketReader, ascii_message
from wow_orin_runtime.lifecycle import ParameterError, run_node

READ_TIMEOUT_S = 0.005  # the loop wakes at least this often to check for a stale stream
REOPEN_S = 1.0
WINDOW_S = 1.0  # the diagnostics' rates and error counts are over this window
DIAG_NAME = "wow_orin_hw: imu"
OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


class ImuPortError(RuntimeError):
    """The serial port cannot be opened at start: one line, exit code 2."""


def configuration_commands(p: ImuParams) -> list[bytes]:
    """Async ASCII output off (register 6), then binary output 1 (register 75) on serial
    port 1 at 800 Hz / divisor with the common-group fields the node reads."""
    mask = sum(1 << FIELDS[f][1] for f in COMMON_FIELDS)
    return [ascii_message("VNWRG,06,0"), ascii_message(f"VNWRG,75,1,{p.rate_divisor},01,{mask:04X}")]


def fill_imu(msg: Imu, fields: dict, r_link_dev: np.ndarray) -> Imu:
    """The Imu message of one decoded packet (header and covariances left as they are)."""
    s = to_imu_link(fields, r_link_dev)
    o = msg.orientation
    o.w, o.x, o.y, o.z = s.orientation_wxyz
    w, a = msg.angular_velocity, msg.linear_acceleration
    w.x, w.y, w.z = s.angular_velocity
    a.x, a.y, a.z = s.specific_force
    return msg


@dataclass
class StreamHealth:
    """What the diagnostics say about the stream: stale (no valid sample for
    `stale_timeout_s`), garbled (bad packets or skipped bytes in the last second), a lost port."""

    stale_timeout_s: float
    last_good: float = -math.inf
    started: float = field(default_factory=time.monotonic)
    port_error: str = ""
    gaps: int = 0  # device timestamps further apart than 1.5 periods (samples lost)
    unusable: int = 0  # valid packets without the fields the node needs, or non-finite
    history: collections.deque = field(default_factory=lambda: collections.deque(maxlen=4096))

    def note(self, now: float, counters: Any) -> None:
        bad = counters.crc_errors + counters.header_errors
        self.history.append((now, counters.packets, bad, counters.bytes_skipped))
        while self.history and now - self.history[0][0] > WINDOW_S:
            self.history.popleft()

    def window(self) -> tuple[float, int, int, int]:
        """(seconds covered, valid packets, bad packets, bytes skipped) in the window."""
        if len(self.history) < 2:
            return 0.0, 0, 0, 0
        (t0, p0, b0, s0), (t1, p1, b1, s1) = self.history[0], self.history[-1]
        return t1 - t0, p1 - p0, b1 - b0, s1 - s0

    def status(self, now: float) -> tuple[int, str]:
        age = now - (self.last_good if self.last_good > -math.inf else self.started)
        span, packets, bad, skipped = self.window()
        garbled = f"garbled: {bad} bad packets, {skipped} bytes skipped in the last {span:.1f} s"
        if self.port_error:
            return ERROR, f"port lost: {self.port_error}"
        if age > self.stale_timeout_s:
            never = " (none yet)" if self.last_good == -math.inf else ""
            tail = f"; {garbled}" if bad or skipped else ""
            return ERROR, f"stale: no valid sample for {age:.3f} s{never}{tail}"
        if bad or skipped:
            return WARN, garbled
        return OK, f"streaming {packets / span if span > 0 else 0.0:.1f} Hz"


class ImuNode(Node):
    def __init__(self) -> None:
        super().__init__("imu_node")
        self.params = self._read_parameters()  # checked before the port opens
        self.frame_id = load_robot().sensors.imu_site
        self.r_link_dev = rpy_matrix(*self.params.mounting_rpy)
        self.reader = PacketReader()
        self.health = StreamHealth(self.params.stale_timeout_s)
        self.port: serial.Serial | None = None
        self.configured = "no" if not self.params.configure else "not yet"
        self._open(fatal=True)
        self.msg = Imu()
        self.msg.header.frame_id = self.frame_id
        self.msg.orientation_covariance = [ROLL_PITCH_VARIANCE, 0.0, 0.0, 0.0, ROLL_PITCH_VARIANCE,
                                           0.0, 0.0, 0.0, YAW_VARIANCE]  # about the world axes
        self.msg.angular_velocity_covariance = rotate_covariance(self.r_link_dev, [GYRO_VARIANCE] * 3)
        self.msg.linear_acceleration_covariance = rotate_covariance(self.r_link_dev, [ACCEL_VARIANCE] * 3)
        # Relative name, as sim_node: `-r __ns:=/robot1` moves it; /diagnostics stays global.
        self.pub = self.create_publisher(Imu, "imu/data", qos_profile_sensor_data)
        self.pub_diag = self.create_publisher(
            DiagnosticArray, "/diagnostics", QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.published = 0
        self.loop_errors = 0  # exceptions while handling the stream (logged, never fatal)
        self.last_device_ns: int | None = None
        self.level = -1
        self.next_diag = 0.0
        self.get_logger().info(
            f"imu_node: VN-100 on {self.params.port} at {self.params.baud} baud, "
            f"{self.params.rate_hz:g} Hz, mounting rpy {list(self.params.mounting_rpy)}, "
            f"configure {self.params.configure}")

    # --- parameters and port -----------------------------------------------------------
    def _read_parameters(self) -> ImuParams:
        """Typed by the table (a wrong type, bound or undeclared name is one line naming it),
        then the checks that join two parameters; a run-time change is refused as read-only."""
        v = IMU_PARAMETERS.declare_all(self)
        IMU_PARAMETERS.attach(self)
        return ImuParams(**{**v, "mounting_rpy": tuple(v["mounting_rpy"])}).check()

    def _open(self, fatal: bool = False) -> bool:
        try:
            self.port = serial.Serial(self.params.port, self.params.baud, timeout=READ_TIMEOUT_S,
                                      write_timeout=0.1)
        except (serial.SerialException, OSError, ValueError) as e:
            if fatal:
                raise ImuPortError(f"port {self.params.port!r}: {clip(str(e))}") from None
            self.health.port_error = f"{self.params.port}: {clip(str(e))}"
            return False
        self.health.port_error = ""
        self.reader.buf.clear()
        if self.params.configure:
            try:
                for cmd in configuration_commands(self.params):
                    self.port.write(cmd)
                self.configured = "commands written"
            except (serial.SerialException, OSError) as e:
                self.configured = f"write failed: {clip(str(e))}"
        return True

    def _lose_port(self, e: Exception) -> None:
        self.health.port_error = f"{self.params.port}: {clip(str(e))}"
        self.get_logger().error(f"imu_node: {self.health.port_error}; reopening every {REOPEN_S:g} s",
                                throttle_duration_sec=5.0)
        try:
            self.port.close()  # type: ignore[union-attr]
        except (serial.SerialException, OSError):
            pass
        self.port = None

    # --- the loop ----------------------------------------------------------------------
    def run(self, stop: threading.Event) -> None:
        """Read, frame, publish; check the stream's health on every wake-up."""
        next_open = 0.0
        while not stop.is_set():
            now = time.monotonic()
            if self.port is None:
                if now >= next_open and not self._open():
                    next_open = now + REOPEN_S
                if self.port is None:
                    self._health(now)
                    stop.wait(0.05)
                    continue
            try:
                data = self.port.read(max(1, self.port.in_waiting))
            except (serial.SerialException, OSError, TypeError) as e:
                self._lose_port(e)
                continue
            try:
                if data:
                    self._on_bytes(data)
                self._health(time.monotonic())
            except Exception as e:  # noqa: BLE001 - a bad sample must not end the node
                self.loop_errors += 1
                self.get_logger().error(f"imu_node: error handling the stream: {clip(repr(e))}",
                                        throttle_duration_sec=1.0)

    def _on_bytes(self, data: bytes) -> None:
        t_rx = self.get_clock().now().nanoseconds
        for framed in self.reader.feed(data):
            if framed.packet is None:
                self._on_ascii(framed.ascii or [])
                continue
            fields = framed.packet.fields
            if not all(k in fields for k in ("angular_rate", "accel")) or not (
                    "quaternion_xyzw" in fields or "ypr_deg" in fields):
                self.health.unusable += 1
                continue
            values = [v for k, v in fields.items() if k != "time_startup_ns"]
            if not np.isfinite(np.concatenate([np.ravel(v) for v in values])).all():
                self.health.unusable += 1
                continue
            self._publish(fields, self.params.sample_stamp_ns(t_rx, framed.packet.size, framed.bytes_after))
            self._note_device_time(fields.get("time_startup_ns"))
            self.health.last_good = time.monotonic()

    def _on_ascii(self, parts: list[str]) -> None:
        """The device's answer to the configuration: its echo of register 75, or an error."""
        if parts[:2] == ["VNWRG", "75"]:
            self.configured = "acknowledged"
        elif parts and parts[0] == "VNERR":
            self.configured = f"refused: {','.join(parts)}"
            self.get_logger().error(f"imu_node: the device refused a command: {','.join(parts)[:80]}",
                                    throttle_duration_sec=5.0)

    def _note_device_time(self, t_ns: Any) -> None:
        if isinstance(t_ns, int):
            if self.last_device_ns is not None and t_ns - self.last_device_ns > 1.5e9 / self.params.rate_hz:
                self.health.gaps += 1
            self.last_device_ns = t_ns

    def _publish(self, fields: dict, stamp_ns: int) -> None:
        self.msg.header.stamp = Time(nanoseconds=stamp_ns).to_msg()
        self.pub.publish(fill_imu(self.msg, fields, self.r_link_dev))
        self.published += 1

    # --- health ------------------------------------------------------------------------
    def _health(self, now: float) -> None:
        self.health.note(now, self.reader.counters)
        level, message = self.health.status(now)
        changed = level != self.level
        if level == ERROR:  # one call site per severity: rclpy's throttle is per call site
            self.get_logger().error(f"imu_node: {message}", throttle_duration_sec=1.0)
        elif level == WARN:
            self.get_logger().warn(f"imu_node: {message}", throttle_duration_sec=1.0)
        elif changed and self.level != -1:
            self.get_logger().info(f"imu_node: {message}")
        self.level = level
        rate = self.params.diagnostics_rate_hz
        if rate > 0 and (changed or now >= self.next_diag):
            self.next_diag = now + 1.0 / rate
            self._diagnostics(level, message)

    def _diagnostics(self, level: int, message: str) -> None:
        c = self.reader.counters
        values = {"port": self.params.port, "baud": str(self.params.baud),
                  "configured": self.configured, "published": str(self.published),
                  "packets": str(c.packets), "crc_errors": str(c.crc_errors),
                  "header_errors": str(c.header_errors), "bytes_skipped": str(c.bytes_skipped),
                  "ascii_messages": str(c.ascii_messages), "unusable_packets": str(self.health.unusable),
                  "sample_gaps": str(self.health.gaps), "loop_errors": str(self.loop_errors),
                  "latency_s": f"{self.params.latency_s:g}",
                  "stale_timeout_s": f"{self.params.stale_timeout_s:g}"}
        st = DiagnosticStatus(name=DIAG_NAME, hardware_id=f"vn100 {self.params.port}", level=level,
                              message=message)
        st.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(arr)

    def close(self) -> None:
        if self.port is not None:
            try:
                self.port.close()
            except (serial.SerialException, OSError):
                pass


def main(argv: list[str] | None = None) -> int:
    return run_node("imu_node", ImuNode, argv, usage=IMU_USAGE, work=lambda node, stop: node.run(stop),
                    errors=(ParameterError, ImuPortError), before_destroy=lambda node: node.close())


if __name__ == "__main__":
    sys.exit(main())
