"""The hardware node's parameters as one typed, validated value, declared once
(`PARAMETERS`: the node's `--help`, its declarations and its refusals read it).

Every bound is checked before a port opens, so a bad value is one line and exit code 2
(`ParameterError`), never a motor command. Gains are bounded by what the A1 packet can
encode at each joint (the encoder would otherwise saturate silently: kp 1e6 went out as
the maximum stiffness), and `damping_kd` must encode to a non-zero K_W, so "damping" is
never a zero-torque command. Every run-time change is refused (read-only: the limits and
buses of a node whose motors may be powered do not change under it), and so is an override
the node does not declare (a misspelt limit must not run with its default).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from wow_orin_description.robot import DesignError, JointSpec, RobotSpec, check_design, load_robot
from wow_orin_hw.a1_protocol import KD_SCALE, KP_SCALE
from wow_orin_hw.calibration import (
    MAX_POWER_ON_TOLERANCE_RAD,
    default_power_on_pose,
    power_on_pose_problem,
)
from wow_orin_hw.units import KD_FACTOR, KP_FACTOR
from wow_orin_runtime.lifecycle import ParameterError
from wow_orin_runtime.parameters import Param, ParameterTable, short

START_MODES = ("idle", "damping", "active")
MAX_RATE_HZ = 1000.0  # a 3-motor A1 bus needs ~0.7 ms of wire time per cycle
MAX_DIAGNOSTICS_RATE_HZ = 100.0
MAX_WATCHDOG_S = 1.0  # longer, and a robot without a commander stays stiff too long
MAX_SOFT_START_S = 10.0
MAX_SHUTDOWN_DAMPING_S = 2.0
MAX_FAILURES = 100
MAX_TEMPERATURE_C = 127.0  # the reply's temperature field is an int8
MAX_JOINT_LIMIT_MARGIN_RAD = 0.5
MAX_CPU_DMA_LATENCY_US = 1_000_000
MAX_TRACKING_ERROR_RAD = 2.0
MAX_TRACKING_ERROR_S = 5.0
_RAW_MAX = 32767  # K_P and K_W are int16 fields, clamped to 0..32767

def clip(text: str, n: int = 160) -> str:
    """A message of ours that quotes something untrusted (an exception's text), cut short."""
    text = " ".join(text.split())
    return text if len(text) <= n else text[: n - 3] + "..."


def gain_limits(joint: JointSpec, gear: float) -> tuple[float, float]:
    """(kp_max, kd_max) at the joint: the largest values the A1 packet encodes there."""
    rr_g2 = joint.transmission_ratio ** 2 * gear * gear
    return (_RAW_MAX / KP_SCALE * KP_FACTOR * rr_g2, _RAW_MAX / KD_SCALE / KD_FACTOR * rr_g2)


def kd_raw(kd: float, joint: JointSpec, gear: float) -> int:
    """The K_W integer a joint-side kd becomes (the driver's arithmetic, then truncation)."""
    r = joint.transmission_ratio
    return int(kd / (r * r) / (gear * gear) * KD_FACTOR * KD_SCALE)



_R = load_robot()
assert _R.design_space is not None  # Wow Orin's table has a design space
PARAMETERS = ParameterTable([
    Param("bus_config", "", str, "bus map YAML (empty: the one shipped with wow_orin_hw)"),
    Param("rate_hz", 200.0, float, "control loop rate on the steady clock, Hz", lo=0.0, lo_open=True,
          hi=MAX_RATE_HZ),
    Param("diagnostics_rate_hz", 5.0, float, "/diagnostics rate, Hz (0: none)", lo=0.0,
          hi=MAX_DIAGNOSTICS_RATE_HZ),
    Param("watchdog_timeout_s", 0.1, float, "/joint_commands silence before damping, s", lo=0.0,
          lo_open=True, hi=MAX_WATCHDOG_S, bounds="at least one control period, 1 / rate_hz"),
    Param("max_consecutive_failures", 3, int, "failed exchanges in a row before a motor faults", lo=1,
          hi=MAX_FAILURES),
    Param("temperature_derate_c", 70.0, float, "motor temperature where torque is derated, °C", lo=0.0,
          lo_open=True, hi=MAX_TEMPERATURE_C, bounds="at most temperature_limit_c"),
    Param("temperature_limit_c", 85.0, float, "motor temperature that faults (damping), °C", lo=0.0,
          lo_open=True, hi=MAX_TEMPERATURE_C),
    Param("derate_factor", 0.5, float, "torque and stiffness scale while derated", lo=0.0, lo_open=True,
          hi=1.0),
    Param("joint_limit_margin_rad", _R.joint_limit_margin_rad, float,
          "measured position beyond a joint limit by more than this faults, rad", lo=0.0,
          hi=MAX_JOINT_LIMIT_MARGIN_RAD),
    Param("kp", [j.kp for j in _R.joints], list, "stiffness per joint in joint-table order, N·m/rad",
          bounds=f"{_R.num_joints} values, each in [0, what the A1 packet encodes at the joint]"),
    Param("kd", [j.kd for j in _R.joints], list, "damping per joint in joint-table order, N·m·s/rad",
          bounds=f"{_R.num_joints} values, each in [0, what the A1 packet encodes at the joint]"),
    Param("damping_kd", [j.kd for j in _R.joints], list, "damping of the damping mode per joint, N·m·s/rad",
          bounds=f"{_R.num_joints} values, each encoding to K_W >= 1"),
    Param("calibration_file", "", str, "zero offsets YAML: read at start if it exists, written by ~/calibrate"),
    Param("calibration_pose", _R.default_pose(), list, "the pose ~/calibrate assumes, rad",
          bounds=f"{_R.num_joints} values within the joint limits"),
    Param("start_mode", "idle", str, "mode at start (active: measure the pose, then ramp the gains)",
          choices=START_MODES),
    Param("soft_start_s", 1.0, float, "every entry to active: gains 0 -> full and targets blended from the "
          "measured pose over this time, s", lo=0.0, lo_open=True, hi=MAX_SOFT_START_S),
    Param("shutdown_damping_s", 0.2, float, "damping before idle at exit, s", lo=0.0, hi=MAX_SHUTDOWN_DAMPING_S),
    Param("emulate", False, bool, "run an in-process A1 emulator on python-can's virtual bus (demos, tests)"),
    Param("emulator_state_file", "", str, "emulate: JSON file the emulator writes its motor states to"),
    Param("emulator_control_file", "", str, "emulate: JSON file the emulator reads faults to inject from"),
    Param("cpu_dma_latency_us", 0, int, "PM QoS wake-up latency bound while the node runs, us (-1: leave as is)",
          lo=-1, hi=MAX_CPU_DMA_LATENCY_US),
    Param("tau_cap", [j.torque_limit for j in _R.joints], list,
          "per joint, the PD torque a packet may command, N·m at the joint (targets capped to q +- tau_cap/kp)",
          bounds=f"{_R.num_joints} values, each in (0, the motor peak through the transmission]"),
    Param("tracking_error_rad", 0.5, float, "active: |target - measured| beyond this ...", lo=0.0, lo_open=True,
          hi=MAX_TRACKING_ERROR_RAD),
    Param("tracking_error_s", 0.5, float, "... held longer than this trips to damping, s", lo=0.0,
          hi=MAX_TRACKING_ERROR_S),
    Param("power_on_pose", default_power_on_pose(_R), list,
          "the pose held at power-up (gantry): resolves the rotor turns and is checked against them, rad",
          bounds=f"{_R.num_joints} values within the joint limits, every flip visible"),
    Param("power_on_tolerance_rad", 0.1, float, "the resolved pose's largest allowed distance from power_on_pose, "
          "rad", lo=0.0, lo_open=True, hi=MAX_POWER_ON_TOLERANCE_RAD),
    Param("thigh", _R.nominal_thigh, float, "the built design's thigh, m (robot_description)",
          bounds=_R.design_space.text()),
    Param("shin", _R.nominal_shin, float, "the built design's shin, m (robot_description)",
          bounds=_R.design_space.text()),
], read_only_reason="the limits, gains and buses of a node whose motors may be powered do not change "
                    "under it", refuse_undeclared=True)


def _default(name: str):
    v = PARAMETERS[name].default
    return tuple(v) if isinstance(v, list) else v


@dataclass(frozen=True)
class HwParams:
    """hw_node's parameters (names, defaults and meaning: the package README)."""

    bus_config: str = _default("bus_config")
    rate_hz: float = _default("rate_hz")
    diagnostics_rate_hz: float = _default("diagnostics_rate_hz")
    watchdog_timeout_s: float = _default("watchdog_timeout_s")
    max_consecutive_failures: int = _default("max_consecutive_failures")
    temperature_derate_c: float = _default("temperature_derate_c")
    temperature_limit_c: float = _default("temperature_limit_c")
    derate_factor: float = _default("derate_factor")
    joint_limit_margin_rad: float = _default("joint_limit_margin_rad")
    kp: tuple[float, ...] = ()
    kd: tuple[float, ...] = ()
    damping_kd: tuple[float, ...] = ()
    calibration_file: str = _default("calibration_file")
    calibration_pose: tuple[float, ...] = ()
    start_mode: str = _default("start_mode")
    soft_start_s: float = _default("soft_start_s")
    shutdown_damping_s: float = _default("shutdown_damping_s")
    emulate: bool = _default("emulate")
    emulator_state_file: str = _default("emulator_state_file")
    emulator_control_file: str = _default("emulator_control_file")
    cpu_dma_latency_us: int = _default("cpu_dma_latency_us")
    tau_cap: tuple[float, ...] = _default("tau_cap")
    tracking_error_rad: float = _default("tracking_error_rad")
    tracking_error_s: float = _default("tracking_error_s")
    power_on_pose: tuple[float, ...] = _default("power_on_pose")
    power_on_tolerance_rad: float = _default("power_on_tolerance_rad")
    thigh: float = _default("thigh")
    shin: float = _default("shin")

    def check(self, spec: RobotSpec) -> HwParams:
        """Raise ParameterError (one line, naming the parameter) unless every value is usable."""
        try:
            check_design(self.thigh, self.shin, spec.design_space)
        except DesignError as e:
            raise ParameterError(f"parameters 'thigh'/'shin': {e}") from None
        for p in PARAMETERS:  # the table's own bounds
            if p.kind in (int, float) or p.choices:
                p.check(getattr(self, p.name))
        if self.watchdog_timeout_s < 1.0 / self.rate_hz:
            raise ParameterError(f"parameter 'watchdog_timeout_s' must be at least one control period "
                                 f"(1 / rate_hz = {1.0 / self.rate_hz:g} s), got {short(self.watchdog_timeout_s)}")
        if self.temperature_derate_c > self.temperature_limit_c:
            raise ParameterError(f"parameter 'temperature_derate_c' must be at most temperature_limit_c "
                                 f"({self.temperature_limit_c:g}), got {short(self.temperature_derate_c)}")
        self._check_per_joint(spec)
        assert spec.a1 is not None, "a robot driven by A1 motors"
        problem = power_on_pose_problem(spec.joints, self.power_on_pose, spec.a1.gear_ratio,
                                        self.power_on_tolerance_rad)
        if problem:
            raise ParameterError(f"parameter 'power_on_pose': {problem}")
        return self

    def _check_per_joint(self, spec: RobotSpec) -> None:
        """The 9-value parameters: one per joint, each within what that joint allows."""
        assert spec.a1 is not None, "a robot driven by A1 motors"
        gear = spec.a1.gear_ratio
        for name in ("kp", "kd", "damping_kd", "calibration_pose", "tau_cap", "power_on_pose"):
            v = getattr(self, name)
            if len(v) != spec.num_joints:
                raise ParameterError(f"parameter {name!r} needs {spec.num_joints} values in "
                                     f"joint-table order {spec.joint_names}, got {len(v)}")
            for x, j in zip(v, spec.joints, strict=True):
                if name in ("calibration_pose", "power_on_pose"):
                    lo, hi, what = j.lower, j.upper, "the joint's limits"
                elif name == "tau_cap":
                    lo, hi, what = 0.0, j.torque_limit, "the motor peak through the transmission"
                else:
                    kp_max, kd_max = gain_limits(j, gear)
                    lo, hi = 0.0, kp_max if name == "kp" else kd_max
                    what = "what the A1 packet encodes at this joint"
                if not (math.isfinite(x) and (lo < x if name == "tau_cap" else lo <= x) and x <= hi):
                    raise ParameterError(f"parameter {name!r}: {j.name} = {short(x)} is outside "
                                         f"[{lo:g}, {hi:.6g}] ({what})")
                if name == "damping_kd" and kd_raw(x, j, gear) < 1:
                    raise ParameterError(
                        f"parameter 'damping_kd': {j.name} = {short(x)} encodes to K_W = 0 "
                        f"(no damping); the smallest usable value there is "
                        f"{(j.transmission_ratio * gear) ** 2 / KD_FACTOR / KD_SCALE:.6g}")
