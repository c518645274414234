"""hw_node's /diagnostics: one controller status and one status per motor.

Kept apart from the node so the node holds the control logic only; everything here reads
the node's state and formats it (values are strings, as diagnostic_msgs wants).
"""

from __future__ import annotations

import math
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from wow_orin_hw.safety import Mode
from wow_orin_hw.transport import FAST_PATH

NAN = math.nan


def node_diagnostics(node: Any) -> DiagnosticArray:
    """The DiagnosticArray of a running HwNode."""
    s = node.safety
    arr = DiagnosticArray()
    arr.header.stamp = node.get_clock().now().to_msg()

    def kv(k: str, v: object) -> KeyValue:
        return KeyValue(key=k, value=str(v))

    def stats(xs: list[float]) -> tuple[float, float]:
        return (sum(xs) / len(xs) * 1e3, max(xs) * 1e3) if xs else (NAN, NAN)

    period, cpu, wall = stats(node.loop_period), stats(node.cycle_cpu), stats(node.cycle_wall)
    top = DiagnosticStatus(name="wow_orin_hw: controller", hardware_id="wow_orin")
    faulted = s.fault or s.estop or (s.mode == Mode.DAMPING and not s.reason.startswith(
        ("requested", "reset", "start")))
    top.level = DiagnosticStatus.ERROR if faulted else DiagnosticStatus.OK
    top.message = f"{s.mode.value}: {s.reason}"
    top.values = [kv("mode", s.mode.value), kv("reason", s.reason),
                  kv("fault", s.fault), kv("estop", s.estop), kv("derate", s.derate),
                  kv("cycle", s.cycle), kv("mode_since_cycle", s.mode_since_cycle),
                  kv("fault_cycle", s.fault_cycle),
                  kv("loop_period_mean_ms", f"{period[0]:.3f}"),
                  kv("loop_period_max_ms", f"{period[1]:.3f}"),
                  kv("cycle_wall_mean_ms", f"{wall[0]:.3f}"),
                  kv("cycle_wall_max_ms", f"{wall[1]:.3f}"),
                  kv("driver_cpu_mean_ms", f"{cpu[0]:.3f}"),
                  kv("driver_cpu_max_ms", f"{cpu[1]:.3f}"),
                  kv("command_age_s", f"{node._now() - node.cmd_time:.3f}"),
                  kv("rejected_commands", node.rejected),
                  kv("damping_requests", node.damping_requests),
                  kv("last_rejected", node.last_reject),
                  kv("polling", "single_thread" if node.driver.buses.single_thread else "threads"),
                  kv("exchange", FAST_PATH),
                  kv("cpu_dma_latency", node.cpu_latency.status),
                  kv("start_mode", node.params.start_mode), kv("start", node.start_status),
                  kv("gain_ramp", f"{node.soft.alpha:.3f}"),
                  kv("hardware_mode", node._hw_mode),
                  kv("calibration", node.calibration.status),
                  kv("power_on", node.calibration.refusal or "ok")]
    arr.status.append(top)
    for i, name in enumerate(node.names):
        bi, mid = node.driver.slots[i]
        bus = node.driver.busmap.buses[bi]
        st = node.driver.stats(i)
        d = DiagnosticStatus(name=f"wow_orin_hw: motor {bus.name}/{mid} ({name})",
                             hardware_id=f"{bus.name}/{mid}")
        missed = node.driver.buses.missed(bi)
        bad = (st.consecutive_failures > 0 or missed > 0 or node.merror[i]
               or node.temperature[i] >= s.config.temperature_derate_c)
        d.level = DiagnosticStatus.WARN if bad else DiagnosticStatus.OK
        d.message = st.last_outcome if not bad else (
            st.last_error or (f"bus {bus.name} missed {missed} cycles" if missed else "derated"))
        d.values = [kv("joint", name), kv("bus", bus.name), kv("motor_id", mid),
                    kv("temperature_c", node.temperature[i]), kv("error_flags", node.merror[i]),
                    kv("crc_errors", st.crc_errors), kv("timeouts", st.timeouts),
                    kv("short_packets", st.short_packets),
                    kv("header_errors", st.header_errors),
                    kv("id_mismatches", st.id_mismatches), kv("io_errors", st.io_errors),
                    kv("stray_replies", st.stray_replies), kv("retries", st.retries),
                    kv("ok", st.ok), kv("exchanges", st.exchanges),
                    kv("consecutive_failures", st.consecutive_failures),
                    kv("bus_missed_cycles", missed),
                    kv("last_outcome", st.last_outcome), kv("last_error", st.last_error)]
        arr.status.append(d)
    return arr
