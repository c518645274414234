"""The typed robot table: joints, transmissions, masses, geometry, design space.

Everything that knows a joint name, a limit or a gear ratio reads it from here
(`load_robot()`), so the sim, the policy and the hardware driver cannot disagree.
Wow Orin's table (robot.yaml) derives its joints from the A1 motor and transmissions; a
fixed comparison robot's table (`wow_orin_description.registry`) gives each joint's torque,
speed and armature directly and has one design, its own segment lengths.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import yaml

_CONFIG = Path(__file__).with_name("robot.yaml")
JOINT_KINDS = ("hip_roll", "hip_yaw", "hip_pitch", "knee", "ankle")
TORQUE_SPEED_MODELS = ("linear", "clamp")


class DesignError(ValueError):
    """A design parameter outside the design space or not a number."""


@dataclass(frozen=True)
class A1Motor:
    gear_ratio: float
    peak_torque_nm: float
    max_speed_rad_s: float
    rotor_inertia_kgm2: float
    mass_kg: float
    torque_speed: str = "linear"  # TORQUE_SPEED_MODELS: the envelope at the motor output

    def __post_init__(self) -> None:
        if self.torque_speed not in TORQUE_SPEED_MODELS:
            raise ValueError(f"robot.yaml: a1.torque_speed must be one of {TORQUE_SPEED_MODELS}, "
                             f"got {self.torque_speed!r}")


@dataclass(frozen=True)
class JointSpec:
    """One actuated joint, all quantities at the joint (after the transmission)."""

    name: str
    kind: str
    transmission: str
    transmission_ratio: float  # joint torque = ratio x motor output torque
    lower: float
    upper: float
    default: float
    kp: float
    kd: float
    torque_limit: float  # N·m at the joint = A1 peak x ratio
    velocity_limit: float  # rad/s at the joint = A1 max speed / ratio
    armature: float  # kg·m², rotor inertia reflected through gear and transmission
    # N·m·s/rad at the joint: the motor's back-EMF as viscous damping, torque_limit /
    # velocity_limit under the linear envelope (0 under `clamp`), so that the torque left
    # after it, clamp(drive) - back_emf_damping * qd, reaches zero at velocity_limit.
    back_emf_damping: float = 0.0

    @property
    def side(self) -> str:
        return self.name.split("_", 1)[0]

    def available_torque(self, qd: float) -> float:
        """Largest torque the motor delivers in the direction of motion at joint speed `qd`."""
        return max(0.0, self.torque_limit - self.back_emf_damping * abs(qd))


@dataclass(frozen=True)
class Masses:
    pelvis: float
    hip_roll_bracket: float
    hip_yaw_bracket: float
    foot: float
    link_linear_density_kg_m: float

    def link(self, length: float) -> float:
        """Mass of a uniform tube of the given length."""
        return self.link_linear_density_kg_m * length

    def leg(self, thigh: float, shin: float) -> float:
        return (
            self.hip_roll_bracket
            + self.hip_yaw_bracket
            + self.foot
            + self.link(thigh)
            + self.link(shin)
        )

    def total(self, thigh: float, shin: float) -> float:
        return self.pelvis + 2.0 * self.leg(thigh, shin)


@dataclass(frozen=True)
class BodyMasses:
    """A fixed robot's masses (kg): the bodies carried once (`body`) and those of one leg
    (`leg`, two of them). The robot has one design, so `total` ignores it."""

    body: dict[str, float]
    leg: dict[str, float]

    def __post_init__(self) -> None:
        bad = [k for k, v in {**self.body, **self.leg}.items() if not (math.isfinite(v) and v > 0)]
        if bad:
            raise ValueError(f"masses_kg: {bad[0]} must be a finite mass > 0")

    def __getitem__(self, name: str) -> float:
        return self.body[name] if name in self.body else self.leg[name]

    def total(self, thigh: float | None = None, shin: float | None = None) -> float:
        return sum(self.body.values()) + 2.0 * sum(self.leg.values())


@dataclass(frozen=True)
class Geometry:
    tube_radius: float
    hip_spacing: float
    hip_drop: float
    pelvis_size: tuple[float, float, float]
    pelvis_center_z: float
    ankle_height: float
    foot_size: tuple[float, float, float]
    foot_forward: float


@dataclass(frozen=True)
class DesignSpace:
    min_m: float
    max_m: float
    resolution_m: float

    def text(self) -> str:
        """The range as help texts show it."""
        return f"the design space, [{self.min_m:g}, {self.max_m:g}] m"

    def grid(self) -> list[float]:
        n = round((self.max_m - self.min_m) / self.resolution_m)
        return [round(self.min_m + i * self.resolution_m, 2) for i in range(n + 1)]


@dataclass(frozen=True)
class Timing:
    """The physics step and the control period (a whole number of physics steps), s."""

    physics_dt_s: float
    control_dt_s: float

    def __post_init__(self) -> None:
        k = self.control_dt_s / self.physics_dt_s if self.physics_dt_s > 0 else 0.0
        if not (self.physics_dt_s > 0 and self.control_dt_s > 0 and abs(k - round(k)) < 1e-9):
            raise ValueError("robot.yaml: timing needs physics_dt_s > 0 and control_dt_s a whole multiple of it")


@dataclass(frozen=True)
class Sensors:
    imu_site: str
    imu_offset: tuple[float, float, float]
    foot_sites: tuple[str, str]
    # The IMU's full scale; a fixed comparison robot (simulation only) states none.
    gyro_range_rad_s: float = math.inf
    accel_range_mps2: float = math.inf


@dataclass(frozen=True)
class RobotSpec:
    """A robot's table. Wow Orin: A1 motors, the shared hip roll (`coupled_joint`), a design
    space. A fixed robot (`design_space` None, `a1` None): its own motors, one design
    (nominal_thigh, nominal_shin), its builder's geometry and its own default-pose rule."""

    a1: A1Motor | None
    transmissions: dict[str, float]
    joints: tuple[JointSpec, ...]
    coupled_joint: str | None
    joint_damping: float
    joint_frictionloss: float
    masses: Masses | BodyMasses
    geometry: Any  # Geometry for Wow Orin; the builder's own dataclass for a fixed robot
    nominal_thigh: float
    nominal_shin: float
    design_space: DesignSpace | None
    sensors: Sensors
    timing: Timing
    raw: dict = field(repr=False, compare=False, default_factory=dict)
    name: str = "wow_orin"
    # A fixed robot's default pose: (spec) -> angles in table order; None = the rule below.
    pose_rule: Callable[[RobotSpec], list[float]] | None = field(default=None, repr=False, compare=False)

    @property
    def joint_limit_margin_rad(self) -> float:
        """How far beyond a joint limit a measured position may lie: past it the hardware
        faults and the policy refuses to enable (one value for both)."""
        return float(self.raw.get("safety", {}).get("joint_limit_margin_rad", 0.0))

    @property
    def fixed_design(self) -> bool:
        return self.design_space is None

    @property
    def part_masses(self) -> Masses:
        """Wow Orin's masses per part (its parametric model's); a fixed robot has none."""
        if not isinstance(self.masses, Masses):
            raise TypeError(f"{self.name}: masses are per body (body_masses), not per part")
        return self.masses

    @property
    def body_masses(self) -> BodyMasses:
        """A fixed robot's masses per body; Wow Orin has none."""
        if not isinstance(self.masses, BodyMasses):
            raise TypeError(f"{self.name}: masses are per part (part_masses), not per body")
        return self.masses

    @property
    def nominal_mass_kg(self) -> float:
        return self.masses.total(self.nominal_thigh, self.nominal_shin)

    @staticmethod
    def leg_length(thigh: float, shin: float) -> float:
        """Leg length l of a design (Froude number, command scaling): the sagittal segments
        from the hip-pitch axis to the ankle axis, thigh + shin, for every robot."""
        return thigh + shin

    def check_design(self, thigh: object, shin: object) -> tuple[float, float]:
        """A design of this robot: in the design space, or a fixed robot's own one."""
        if not self.fixed_design:
            return check_design(thigh, shin, self.design_space)
        want = (self.nominal_thigh, self.nominal_shin)
        try:
            got = (float(thigh), float(shin))  # type: ignore[arg-type]
        except (TypeError, ValueError):
            got = (math.nan, math.nan)
        if not all(abs(g - w) <= 1e-6 for g, w in zip(got, want, strict=True)):
            raise DesignError(f"{self.name} has one design, thigh {want[0]:.4g} m and shin {want[1]:.4g} m, "
                              f"got {thigh!r}, {shin!r}")
        return want

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.joints]

    @property
    def num_joints(self) -> int:
        return len(self.joints)

    @property
    def roll_joint(self) -> JointSpec:
        return next(j for j in self.joints if j.kind == "hip_roll")

    def joint(self, name: str) -> JointSpec:
        for j in self.joints:
            if j.name == name:
                return j
        raise KeyError(f"unknown joint {name!r}; known: {self.joint_names}")

    def default_pose(self, thigh: float | None = None, shin: float | None = None) -> list[float]:
        """The standing pose for a design, in joint-table order.

        The knee keeps its table angle; hip pitch puts each ankle straight under its hip
        (T sin a + S sin(a + knee) = 0) and the ankle keeps the sole flat, so every design
        in the space stands over its feet. Without a design: the table's nominal values.
        A fixed robot with a `pose_rule` uses that rule (its design is fixed).
        """
        if self.pose_rule is not None:
            return list(self.pose_rule(self))
        pose = {j.name: j.default for j in self.joints}
        if thigh is not None and shin is not None:
            for side in ("left", "right"):
                knee = pose[f"{side}_knee"]
                a = math.atan2(-shin * math.sin(knee), thigh + shin * math.cos(knee))
                pose[f"{side}_hip_pitch"] = a
                pose[f"{side}_ankle"] = -(a + knee)
        return [pose[j.name] for j in self.joints]


def check_design(thigh: object, shin: object, space: DesignSpace | None = None) -> tuple[float, float]:
    """Validate a (thigh, shin) design; raise DesignError naming the bad parameter."""
    space = space or load_robot().design_space
    assert space is not None
    out = []
    for name, value in (("thigh", thigh), ("shin", shin)):
        try:
            v = float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise DesignError(
                f"{name} must be a number in [{space.min_m:.2f}, {space.max_m:.2f}] m, got {value!r}"
            ) from None
        if not math.isfinite(v) or not (space.min_m - 1e-9 <= v <= space.max_m + 1e-9):
            raise DesignError(
                f"{name} = {value!r} m is outside the allowed range "
                f"[{space.min_m:.2f}, {space.max_m:.2f}] m"
            )
        out.append(v)
    return out[0], out[1]


def _joint(entry: dict, a1: A1Motor, transmissions: dict[str, float]) -> JointSpec:
    if entry["kind"] not in JOINT_KINDS:
        raise ValueError(f"robot.yaml: joint {entry['name']}: unknown kind {entry['kind']!r}")
    ratio = float(transmissions[entry["transmission"]])
    torque, speed = a1.peak_torque_nm * ratio, a1.max_speed_rad_s / ratio
    return JointSpec(
        name=entry["name"],
        kind=entry["kind"],
        transmission=entry["transmission"],
        transmission_ratio=ratio,
        lower=float(entry["lower"]),
        upper=float(entry["upper"]),
        default=float(entry["default"]),
        kp=float(entry["kp"]),
        kd=float(entry["kd"]),
        torque_limit=torque,
        velocity_limit=speed,
        armature=a1.rotor_inertia_kgm2 * (a1.gear_ratio * ratio) ** 2,
        back_emf_damping=torque / speed if a1.torque_speed == "linear" else 0.0,
    )


def _direct_joint(entry: dict, torque_speed: str) -> JointSpec:
    """A joint of a fixed robot: its own motor, torque / speed limits and armature at the joint.
    The envelope is the same rule as Wow Orin's (back-EMF damping torque / speed, `linear`)."""
    if entry["kind"] not in JOINT_KINDS:
        raise ValueError(f"joint {entry['name']}: unknown kind {entry['kind']!r}")
    torque, speed = float(entry["torque_limit"]), float(entry["velocity_limit"])
    if not (torque > 0 and speed > 0):
        raise ValueError(f"joint {entry['name']}: torque_limit and velocity_limit must be > 0")
    return JointSpec(
        name=entry["name"], kind=entry["kind"], transmission="motor", transmission_ratio=1.0,
        lower=float(entry["lower"]), upper=float(entry["upper"]), default=float(entry["default"]),
        kp=float(entry.get("kp", 0.0)), kd=float(entry.get("kd", 0.0)), torque_limit=torque, velocity_limit=speed,
        armature=float(entry["armature"]),
        back_emf_damping=torque / speed if torque_speed == "linear" else 0.0,
    )


def fixed_robot_from_dict(raw: dict, geometry: Any, timing: Timing,
                          pose_rule: Callable[[RobotSpec], list[float]] | None = None) -> RobotSpec:
    """A fixed comparison robot's spec from its YAML mapping (`wow_orin_description.registry`):
    `geometry` is its builder's parsed geometry; `timing` is Wow Orin's (same settings)."""
    name = str(raw["name"])
    torque_speed = str(raw["motors"]["torque_speed"])
    if torque_speed not in TORQUE_SPEED_MODELS:
        raise ValueError(f"{name}: motors.torque_speed must be one of {TORQUE_SPEED_MODELS}")
    joints = tuple(_direct_joint(e, torque_speed) for e in raw["joints"])
    names = [j.name for j in joints]
    if len(set(names)) != len(names):
        raise ValueError(f"{name}: duplicate joint names")
    for j in joints:
        if not j.lower <= j.default <= j.upper:
            raise ValueError(f"{name}: joint {j.name}: default outside its limits")
    s = raw["sensors"]
    return RobotSpec(
        a1=None, transmissions={}, joints=joints, coupled_joint=None,
        joint_damping=float(raw["joint_dynamics"]["damping"]),
        joint_frictionloss=float(raw["joint_dynamics"]["frictionloss"]),
        masses=BodyMasses(*({k: float(v) for k, v in raw["masses_kg"][part].items()} for part in ("body", "leg"))),
        geometry=geometry,
        nominal_thigh=float(raw["design"]["thigh_m"]), nominal_shin=float(raw["design"]["shin_m"]),
        design_space=None,
        sensors=Sensors(imu_site=s["imu_site"], imu_offset=tuple(float(x) for x in s["imu_offset"]),  # type: ignore[arg-type]
                        foot_sites=tuple(s["foot_sites"])),
        timing=timing, raw=raw, name=name, pose_rule=pose_rule,
    )


def robot_from_dict(raw: dict) -> RobotSpec:
    """Build the typed spec from the YAML mapping (what `load_robot` reads)."""
    motor: dict[str, Any] = {k: (str(v) if k == "torque_speed" else float(v)) for k, v in raw["a1"].items()}
    a1 = A1Motor(**motor)
    transmissions = {k: float(v) for k, v in raw["transmissions"].items()}
    joints = tuple(_joint(e, a1, transmissions) for e in raw["joints"])
    names = [j.name for j in joints]
    if len(set(names)) != len(names):
        raise ValueError("robot.yaml: duplicate joint names")
    for j in joints:
        if not j.lower <= j.default <= j.upper:
            raise ValueError(f"robot.yaml: joint {j.name}: default outside its limits")
    g = raw["geometry_m"]
    return RobotSpec(
        a1=a1,
        transmissions=transmissions,
        joints=joints,
        coupled_joint=raw["coupled_joint"],
        joint_damping=float(raw["joint_dynamics"]["damping"]),
        joint_frictionloss=float(raw["joint_dynamics"]["frictionloss"]),
        masses=Masses(**{k: float(v) for k, v in raw["masses_kg"].items()}),
        geometry=Geometry(
            tube_radius=float(g["tube_radius"]),
            hip_spacing=float(g["hip_spacing"]),
            hip_drop=float(g["hip_drop"]),
            pelvis_size=tuple(float(x) for x in g["pelvis_size"]),  # type: ignore[arg-type]
            pelvis_center_z=float(g["pelvis_center_z"]),
            ankle_height=float(g["ankle_height"]),
            foot_size=tuple(float(x) for x in g["foot_size"]),  # type: ignore[arg-type]
            foot_forward=float(g["foot_forward"]),
        ),
        nominal_thigh=float(raw["nominal"]["thigh_m"]),
        nominal_shin=float(raw["nominal"]["shin_m"]),
        design_space=DesignSpace(**{k: float(v) for k, v in raw["design_space"].items()}),
        sensors=Sensors(
            imu_site=raw["sensors"]["imu_site"],
            imu_offset=tuple(float(x) for x in raw["sensors"]["imu_offset"]),  # type: ignore[arg-type]
            foot_sites=tuple(raw["sensors"]["foot_sites"]),
            gyro_range_rad_s=float(raw["sensors"]["gyro_range_rad_s"]),
            accel_range_mps2=float(raw["sensors"]["accel_range_mps2"]),
        ),
        timing=Timing(**{k: float(v) for k, v in raw["timing"].items()}),
        raw=raw,
    )


def load_robot_file(path: str | Path) -> RobotSpec:
    return robot_from_dict(yaml.safe_load(Path(path).read_text()))


@lru_cache(maxsize=1)
def load_robot() -> RobotSpec:
    """The robot table shipped with this package."""
    return load_robot_file(_CONFIG)
