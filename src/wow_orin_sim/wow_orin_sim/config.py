"""Typed configuration of the physics engine: backend, timing, domain randomisation, pushes."""

from __future__ import annotations

from dataclasses import dataclass, field

from wow_orin_description import load_robot


def _check_range(name: str, lo_hi: tuple[float, float]) -> None:
    lo, hi = lo_hi
    if not lo <= hi:
        raise ValueError(f"{name}: lower bound {lo} > upper bound {hi}")


@dataclass(frozen=True)
class RandomizationConfig:
    """Per-robot domain randomisation ranges (uniform). `enabled=False` gives nominal models.

    `streams` = 0: each robot its own draw, redrawn at every reset. `streams` = k >= 1: k draws
    per seed, robot i taking number i % k and keeping it across resets until the engine is
    re-seeded (the SERL fair rule: replica k of every individual meets the same friction,
    mass and motors for a whole evolution chunk, as it meets the same commands and pushes)."""

    enabled: bool = False
    floor_friction: tuple[float, float] = (0.4, 1.25)
    added_base_mass_kg: tuple[float, float] = (-0.5, 1.5)
    com_offset_m: tuple[float, float] = (-0.02, 0.02)  # per axis, pelvis COM
    motor_strength: tuple[float, float] = (0.9, 1.1)  # torque-limit scale per joint
    kp_scale: tuple[float, float] = (0.9, 1.1)  # PD gain scale per joint (kp and kd)
    joint_damping_scale: tuple[float, float] = (0.8, 1.2)
    streams: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.streams, int) or self.streams < 0:
            raise ValueError(f"randomization streams must be an int >= 0, got {self.streams!r}")
        for f in ("floor_friction", "added_base_mass_kg", "com_offset_m", "motor_strength",
                  "kp_scale", "joint_damping_scale"):
            _check_range(f, getattr(self, f))


@dataclass(frozen=True)
class PushConfig:
    """Pushes as velocity kicks on the pelvis every `interval_s` (0 disables).

    `shared=True` draws one push per interval for all robots (the SERL fair rule: every
    individual is hit at the same time with the same magnitude); with `streams` = k > 1,
    k pushes per interval, robot i taking number i % k (replica k of every design gets the
    same push, different replicas different ones). `shared=False`: each robot its own."""

    interval_s: float = 0.0
    max_velocity_mps: float = 0.5  # xy kick, uniform in [-max, max] per axis
    shared: bool = True
    first_s: float | None = None  # time of the first push; None = interval_s
    streams: int = 1

    def __post_init__(self) -> None:
        if self.interval_s < 0 or self.max_velocity_mps < 0:
            raise ValueError("push interval_s and max_velocity_mps must be >= 0")
        if self.streams < 1:
            raise ValueError("push streams must be >= 1")
        if self.first_s is not None and self.first_s < 0:
            raise ValueError("push first_s must be >= 0")


BACKENDS = ("mujoco", "warp")  # C MuJoCo on CPU threads (engine.py); MuJoCo Warp (warp_engine.py)
DEVICES = ("cpu", "cuda")  # where the warp backend runs; the mujoco backend is cpu only


def check_backend(backend: str, device: str) -> None:
    """One line naming what is wrong with a backend/device pair."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if device not in DEVICES:
        raise ValueError(f"device must be one of {DEVICES}, got {device!r}")
    if backend == "mujoco" and device != "cpu":
        raise ValueError(f"the mujoco backend runs on the cpu only, got device {device!r} (use backend warp)")


@dataclass(frozen=True)
class EngineConfig:
    physics_dt: float = field(default_factory=lambda: load_robot().timing.physics_dt_s)
    control_dt: float = field(default_factory=lambda: load_robot().timing.control_dt_s)
    n_threads: int = 0  # 0: one per CPU core
    coupling: str = "parallel"
    # Per-joint PD gain overrides by joint name (passed to ModelOptions); empty = the
    # description's joint table. The sim node fills them from its `kp`/`kd` parameters.
    kp: dict[str, float] = field(default_factory=dict)
    kd: dict[str, float] = field(default_factory=dict)
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    push: PushConfig = field(default_factory=PushConfig)
    backend: str = "mujoco"  # BACKENDS
    device: str = "cpu"  # DEVICES (warp backend)

    def __post_init__(self) -> None:
        check_backend(self.backend, self.device)
        if self.physics_dt <= 0 or self.control_dt <= 0:
            raise ValueError("physics_dt and control_dt must be > 0")
        k = self.control_dt / self.physics_dt
        if abs(k - round(k)) > 1e-6 or round(k) < 1:
            raise ValueError(
                f"control_dt ({self.control_dt}) must be a whole multiple of physics_dt "
                f"({self.physics_dt})")
        for name, gains in (("kp", self.kp), ("kd", self.kd)):
            for joint, g in gains.items():
                if not (isinstance(g, int | float) and g >= 0 and g < float("inf")):
                    raise ValueError(f"{name}[{joint}] must be a finite number >= 0, got {g!r}")

    @property
    def decimation(self) -> int:
        return round(self.control_dt / self.physics_dt)
