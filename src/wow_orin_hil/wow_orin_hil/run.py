"""The HIL sequence: calibrate once in the jig; power up, resolve, check, damping ->
activate -> stand -> the demo's cmd_vel profile (with a fault if asked) -> shutdown."""

from __future__ import annotations

import argparse
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from wow_orin_bringup.demo import executable, metrics
from wow_orin_description import load_robot
from wow_orin_description.commands import ACTIVE
from wow_orin_hil.faults import (
    CRC_BURST_CYCLES,
    EARLY_SLACK_S,
    REFERENCE_MOTOR,
    WATCHDOG_LOOKBACK,
    FaultSpec,
    fault_took_effect,
    first_damping_packet,
    visits,
    watchdog_start,
)
from wow_orin_hil.plant import LATENCY_TOL_RAD, Plant
from wow_orin_hil.plant_table import PlantTable
from wow_orin_hil.session import (
    BAG_TOPICS,
    Nodes,
    SessionError,
    call,
    host_bus_config,
    hw_node_cmd,
    percentiles_ms,
    ros_args,
    wait_for,
)
from wow_orin_hw.a1_protocol import MODE_IDLE
from wow_orin_hw.calibration import default_power_on_pose
from wow_orin_hw.config import load_bus_map

# hw_node's parameters in the HIL: its defaults but the watchdog at 1.0 s and the policy's
# sensor timeout at 0.25 s instead of 0.1 s, and 6 failed cycles instead of 3 before a motor
# trips: on a shared 2-core machine a process is starved for 100+ ms now and then (the
# Python emulators and the policy alike), which the robot's own computer does not do. The
# fault bounds are stated in these parameters.
HW = {"rate_hz": 200.0, "max_consecutive_failures": 6, "watchdog_timeout_s": 1.0,
      "soft_start_s": 1.0}
SENSOR_TIMEOUT_S = 0.25
POLICY_RAMP_S = 1.0  # policy_node's ramp_time: measured pose -> default pose
START_TIMEOUT_S = 120.0  # nodes up and the first activation (torch imports on a slow machine)
FAULT_AT = 0.4  # of the profile: walking at full speed, mid-stride
DETECT_TIMEOUT_S = 5.0


class Run:
    """One session on a fresh plant; `a` is the parsed command line."""

    def __init__(self, rec: Any, a: argparse.Namespace, table: PlantTable, bundle: Any,
                 logdir: Path, env: dict[str, str], stop: threading.Event) -> None:
        self.rec, self.a, self.bundle, self.stop_ev = rec, a, bundle, stop
        self.spec = load_robot()
        self.logdir = logdir
        self.nodes = Nodes(env, logdir)
        self.rng = np.random.default_rng(a.seed)
        self.table = table.with_turns(self.rng)
        self.plant: Plant | None = None
        self.plant_seed: int | None = None  # IMU noise and bias of the run's plant
        self.t_start = time.monotonic()
        self.phases: dict[str, float] = {}  # wall s since the start at each stage
        self.retries = 1  # the bus map's extra attempts per cycle (start_nodes reads them)

    def mark(self, stage: str) -> None:
        self.phases[stage] = round(time.monotonic() - self.t_start, 2)

    def _plant(self, pose: list[float]) -> Plant:
        seed = self.plant_seed = int(self.rng.integers(0, 2**31))
        self.plant = Plant(self.spec, self.table, (self.bundle.thigh, self.bundle.shin), pose,
                           rate_hz=HW["rate_hz"], seed=seed)
        self.plant.on_step.append(self.rec.on_plant_step)
        self.plant.gate = self.rec.policy_gate
        self.rec.packet_carries = self.plant.carries
        self.rec.push = self.plant.push
        return self.plant.start()

    def _wait(self, cond, what: str, timeout: float) -> None:
        wait_for(cond, what, timeout, self.nodes, self.stop_ev)

    def close(self) -> None:
        """hw_node first (it damps, then idles the motors while the plant still runs), then
        the others; then the plant."""
        self.nodes.stop("hw_node")
        self.nodes.stop_all(("policy_node", "imu_node", "record"))
        if self.plant is not None:
            self.plant.stop()
        self.mark("closed")

    # --- calibration, once, in the jig ---------------------------------------------------
    def calibrate(self, path: Path) -> str:
        """The plant holds the calibration pose (hw_node's calibration_pose: the default
        pose); hw_node in idle measures the sub-turn offsets into `path`."""
        plant = self._plant(self.spec.default_pose())
        bus = host_bus_config(plant, self.a.bus_config, self.logdir / "bus.yaml")
        path.unlink(missing_ok=True)
        self.nodes.start("hw_node", hw_node_cmd(bus, path, "idle"))
        self._wait(lambda: self.rec.hw_mode == "idle", "hw_node's hardware_mode", START_TIMEOUT_S)
        ok, msg = False, ""
        deadline = time.monotonic() + 10.0
        while not ok and time.monotonic() < deadline:
            ok, msg = call(self.rec, "calibrate", self.stop_ev)
            time.sleep(0.0 if ok else 0.2)
        if not ok:
            raise SessionError(f"~/calibrate failed: {msg}")
        return msg

    # --- the walk ------------------------------------------------------------------------
    def start_nodes(self, cal: Path) -> None:
        plant = self._plant(default_power_on_pose(self.spec))
        bus = host_bus_config(plant, self.a.bus_config, self.logdir / "bus.yaml")
        self.retries = max(b.retries for b in load_bus_map(bus).buses)  # the fault bounds count them
        n = self.nodes
        n.start("policy_node", [executable("wow_orin_policy", "policy_node"),
                                *ros_args({"bundle": self.bundle.path, "use_sim_time": True,
                                           "sensor_timeout": SENSOR_TIMEOUT_S})])
        n.start("imu_node", [executable("wow_orin_hw", "imu_node"),
                             *ros_args({"port": plant.imu.path, "use_sim_time": True})])
        # All at once: torch loads for seconds meanwhile (the HIL's bus timeouts allow it).
        n.start("hw_node", hw_node_cmd(bus, cal, "damping",
                                       {k: HW[k] for k in ("watchdog_timeout_s",
                                                            "max_consecutive_failures")}))
        if self.a.bag:
            n.start("record", [executable("wow_orin_bag", "record"), "-o", self.a.bag,
                               *BAG_TOPICS])

    def activate(self) -> tuple[str, str]:
        """("", "") once active; else (outcome, reason)."""
        rec = self.rec
        self._wait(lambda: rec.hw_mode != "", "hw_node's hardware_mode", START_TIMEOUT_S)
        deadline = time.monotonic() + START_TIMEOUT_S
        while True:  # a power-on refusal comes at once; the policy takes seconds to command
            if not rec.gating and rec.last_command_s > -1.0:
                rec.gating = True  # from the policy's first command on, time waits for it
                self.mark("commanded")
            ok, msg = call(rec, "activate", self.stop_ev)
            if ok:
                rec.gating = True
                break
            transient = any(w in msg for w in ("not resolved yet", "fresh", "no measured position"))
            if (msg.startswith("activation refused") and not transient) or time.monotonic() > deadline:
                return "refused", msg
            time.sleep(0.2)
            self.nodes.check()
        self._wait(lambda: rec.hw_mode not in ("damping", "idle", ""), "leaving damping", 10.0)
        self._wait(lambda: rec.hw_mode != "ramping", "the soft start", 10.0 + HW["soft_start_s"])
        if rec.hw_mode != ACTIVE:
            return "damped", f"during the soft start: {rec.hw_reason}"
        # Out of the jig into the gantry while the policy ramps to its default pose, then
        # lowered: the robot stands where the pure-sim run starts.
        self.mark("active")
        assert self.plant is not None  # started (_plant) before the nodes
        self.plant.gantry()
        t_ramp = self.sim_s() + POLICY_RAMP_S + 0.1
        self._wait(lambda: self.sim_s() >= t_ramp or rec.hw_mode != ACTIVE, "the policy's ramp",
                   60.0)
        if rec.hw_mode != ACTIVE:
            return "damped", f"in the gantry: {self._reason()}"
        self.plant.release()
        self.mark("released")
        return "", ""

    def sim_s(self) -> float:
        assert self.plant is not None  # started (_plant) before the nodes
        return self.plant.sim_time

    def stand_and_walk(self, fault: FaultSpec | None) -> tuple[str, str, dict | None]:
        rec, a = self.rec, self.a
        t_end = self.sim_s() + a.stand_s
        self._wait(lambda: self.sim_s() >= t_end or rec.hw_mode != ACTIVE, "the stand",
                   60.0 + 20.0 * a.stand_s)
        if rec.hw_mode != ACTIVE:
            return "damped", f"in the stand, before the walk: {self._reason()}", None
        rec.arm()
        self.mark("walk")
        injected = None
        fault_at = FAULT_AT * a.duration if fault else float("inf")
        self._wait(lambda: (rec.t0 is not None and rec.sim_t >= min(a.duration, fault_at))
                   or rec.hw_mode != ACTIVE, "the walk", 120.0 + 20.0 * a.duration)
        if fault is not None and rec.hw_mode == ACTIVE:
            injected = self.inject(fault)
        elif rec.hw_mode == ACTIVE:
            return "walked", "the profile completed", None
        time.sleep(0.5)  # the diagnostics catch up with the reason
        return "damped", self._reason(), injected

    def _reason(self) -> str:
        return f"hw_node {self.rec.hw_mode}: {self.rec.hw_reason}"

    # --- faults --------------------------------------------------------------------------
    def inject(self, fault: FaultSpec) -> dict[str, Any]:
        """Inject `fault`, wait for the first damping packet at a healthy motor, measure."""
        plant = self.plant
        assert plant is not None  # started (_plant) before the nodes
        ref = plant.motors[REFERENCE_MOTOR]
        bus = plant.emulator.bus_of(REFERENCE_MOTOR)
        faulted = plant.motors.get(fault.motor) if fault.at_motor else None
        n0, t0, sim0 = ref.commands, time.monotonic(), plant.sim_time
        f0 = faulted.commands if faulted is not None else 0
        if fault.at_motor:
            plant.emulator.apply_control(fault.motor_control())
        elif fault.kind == "imu_silent":
            self.rec.imu_gating = False  # the IMU is gone: time must not wait for it
            plant.imu.mode = "silent"
        else:
            self.rec.gating = False  # no commander any more: the plant runs on
            self.nodes.kill("policy_node")
        pkt = None
        deadline = time.monotonic() + DETECT_TIMEOUT_S
        while pkt is None and time.monotonic() < deadline:
            with bus.lock:
                hist = list(ref.history)
            pkt = first_damping_packet(hist, n0)
            if fault.kind == "crc_burst" and ref.commands - n0 >= CRC_BURST_CYCLES:
                plant.emulator.apply_control({"motors": {}})  # the burst ends
            time.sleep(0.002)
        out: dict[str, Any] = {"spec": fault.kind, "motor": fault.motor if fault.at_motor else None,
               "unit": fault.unit, "bound": fault.bound(HW, self.bundle.control_dt, SENSOR_TIMEOUT_S, self.retries)}
        if pkt is None:
            return {**out, "detected": False, "measured": None}
        sim = plant.stats.sim_at(pkt["t"]) - sim0
        with bus.lock:  # the bus's packet order, read once the damping packet is seen
            on_bus = sorted((c["t"], mid) for mid, m in bus.motors.items() for c in m.history)
        t_from = t0
        if faulted is not None:  # cycles count from when the fault met the motor
            with plant.emulator.bus_of(fault.motor).lock:
                t_from = fault_took_effect(list(faulted.history), f0, t0)
            out["took_effect_s"] = round(t_from - t0, 4)  # after the injection call
        # Visits need the bus's history back to the injection (HISTORY packets per motor);
        # past it, the packet count: an upper bound, never an undercount.
        complete = any(t <= t_from for t, mid in on_bus if mid == ref.motor_id)
        cycles = visits(on_bus, ref.motor_id, t_from, pkt["t"]) if complete else pkt["n"] - n0
        measured: float = sim if fault.unit == "sim_s" else cycles
        if fault.kind == "policy_killed":  # hw_node's cycles from its watchdog's deadline
            start = self.watchdog_began()
            deadline = start + HW["watchdog_timeout_s"]
            measured = visits(on_bus, ref.motor_id, deadline, pkt["t"])
            out["watchdog_from_s"] = round(start - t0, 4)  # from the kill
            out["deadline_s"] = round(deadline - t0, 4)  # from the kill
            out["early"] = pkt["t"] < deadline - EARLY_SLACK_S
        if faulted is not None:  # its packets, retries included: what the detector counted
            out["faulted_motor_packets"] = faulted.commands - f0
        if fault.kind == "policy_killed" and self.rec.commands:
            # The watchdog counts from the last command hw_node heard: when this process
            # heard its last one, from the kill (> 0: delivered after it).
            out["last_command_heard_s"] = round(self.rec.commands[-1][1] - t0, 4)
        return {**out, "detected": True, "measured": measured, "cycles": cycles,
                "reference_packets": pkt["n"] - n0,
                "sim_s": round(sim, 4), "wall_s": round(pkt["t"] - t_from, 4),
                "within_bound": measured <= out["bound"] + 1e-9 and not out.get("early", False)}

    def watchdog_began(self) -> float:
        """When hw_node's watchdog began to count (`faults.watchdog_start`): the newest policy
        command whose latency-joint target reached the bus, from this process's stamps."""
        plant = self.plant
        assert plant is not None  # started (_plant) before the nodes
        heard = [(arrived, plant.rotor_target(plant.latency_joint, q))
                 for _ns, _rx, q, arrived in list(self.rec.commands)[-WATCHDOG_LOOKBACK:]]
        if not heard:  # not armed: the newest arrival is all there is
            return self.rec.arrived_wall
        return watchdog_start(heard, list(plant.packet_log), LATENCY_TOL_RAD)

    # --- figures -------------------------------------------------------------------------
    def command_latency(self) -> tuple[dict[str, float | None], dict[str, float | None]]:
        """From the /clock tick a policy command was computed at (its stamp) to the first
        A1 packet carrying its target (the target read back through the true table at the
        latency joint): wall time, and plant time (the steps in between)."""
        rec, plant = self.rec, self.plant
        assert plant is not None  # started (_plant) before the nodes
        pk = list(plant.packet_log)
        out: list[float] = []
        sim: list[float] = []
        k = 0
        for ns, _rx, q, _arrived in list(rec.commands):
            t0 = rec.clock_wall.get(ns)
            if t0 is None:
                continue
            want = plant.rotor_target(plant.latency_joint, q)
            while k < len(pk) and pk[k][0] < t0:
                k += 1
            for t, qr in pk[k:k + 200]:
                if abs(qr - want) < LATENCY_TOL_RAD:
                    out.append(t - t0)
                    sim.append(plant.stats.sim_at(t) - plant.stats.sim_at(t0))
                    break
        return percentiles_ms(out), percentiles_ms(sim)

    def command_gap_ms(self) -> float | None:
        """The longest wall time between two policy commands heard in the walk (hw_node's
        watchdog counts the same gap on its side)."""
        rx = [w for _ns, w, _q, _arrived in list(self.rec.commands)]
        return round(1e3 * float(np.max(np.diff(rx))), 3) if len(rx) > 1 else None

    def ended_idle(self) -> bool:
        """After the shutdown every listening motor's last packet is idle."""
        assert self.plant is not None  # started (_plant) before the nodes
        return all(m.last_command.get("mode") == MODE_IDLE for m in self.plant.motors.values()
                   if not m.faults.disconnected)

    def report(self, outcome: str, reason: str, fault: dict | None) -> dict[str, Any]:
        rec = self.rec
        spec = self.spec
        assert self.plant is not None  # started (_plant) before the nodes
        walked_any = rec.t0 is not None and len(rec.odom) >= 2
        fig = metrics(rec, spec.masses.total(self.bundle.thigh, self.bundle.shin),
                      settle_s=min(1.5, 0.1 * self.a.duration)) if walked_any else {}
        latency, latency_sim = self.command_latency()
        return {
            "outcome": outcome, "reason": reason,
            "distance_m": fig.get("distance_m", 0.0), "falls": fig.get("falls", 0),
            "tracking_error_mps": fig.get("tracking_error_mps"),
            "profile": self.a.profile, "phases": fig.get("phases"), "pushes_s": fig.get("pushes_s", []),
            "command_latency_ms": latency, "command_latency_sim_ms": latency_sim,
            "cycles_on_time_fraction": round(self.plant.stats.on_time_fraction(self.plant.period), 4),
            "clock_holds": {"count": len(self.plant.stats.holds_s),
                            "wall_ms": percentiles_ms(list(self.plant.stats.holds_s)),
                            "fail_opens": self.plant.stats.gate_fail_opens,
                            "target_timeouts": rec.target_timeouts,
                            "between_ticks_opens": rec.between_ticks_opens,
                            "command_gap_wall_ms_max": self.command_gap_ms()},
            "watchdog_trips": rec.watchdog_trips,
            "fault": fault,
            "powerup_turns": {m.joint: m.powerup_turns for m in self.table.motors},
            "plant_seed": self.plant_seed,
            "plant_cycles": self.plant.cycles,
            "plant_step_ms_mean": round(1e3 * float(np.mean(self.plant.stats.step_s)), 3),
            "sim_time_s": round(self.sim_s(), 3),
            "phases_wall_s": self.phases,
        }
