"""What every SERL task shares: its typed config and the reward terms of the
legged-locomotion literature (legged_gym / unitree_rl_gym / MuJoCo Playground).

A task is its MDP declared as named terms: reward weights over REWARD_TERMS, and the
termination, observation and event terms it uses (terminations.py, observations.py,
events.py); an unknown name is refused when the config is built."""

from __future__ import annotations

from dataclasses import dataclass, field

from serl_codesign.tasks.events import DEFAULT_EVENTS, EVENT_TERMS
from serl_codesign.tasks.observations import CRITIC_TERMS, DEFAULT_CRITIC, DEFAULT_PRIVILEGED, PRIVILEGED_TERMS
from serl_codesign.tasks.terminations import DEFAULT_TERMINATIONS, TERMINATION_TERMS
from wow_orin_description.falls import FALL
from wow_orin_policy.arrays import Array, namespace


@dataclass(frozen=True)
class CommandConfig:
    """Velocity commands, resampled every `resample_s`. `standing_prob` of the draws are zero
    commands; each axis of the other draws is zeroed with probability `axis_zero_prob` (0:
    no extra random numbers are drawn, so the SERL tasks' streams are unchanged)."""

    vx: tuple[float, float] = (-0.2, 0.8)
    vy: tuple[float, float] = (-0.2, 0.2)
    yaw_rate: tuple[float, float] = (-0.5, 0.5)
    resample_s: float = 5.0
    standing_prob: float = 0.1
    axis_zero_prob: float = 0.0

    def __post_init__(self) -> None:
        for name in ("standing_prob", "axis_zero_prob"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"commands.{name} must be in [0, 1], got {getattr(self, name)}")
        for name in ("vx", "vy", "yaw_rate"):
            lo, hi = getattr(self, name)
            if not lo <= hi:
                raise ValueError(f"commands.{name}: lower bound {lo} > upper bound {hi}")


@dataclass(frozen=True)
class TaskConfig:
    name: str
    commands: CommandConfig = field(default_factory=CommandConfig)
    episode_length_s: float = 20.0
    push_interval_s: float = 5.0
    push_max_velocity_mps: float = 0.4
    action_scale: float = 0.25
    action_clip: float = 5.0
    tracking_sigma: float = 0.25
    swing_height_m: float = 0.06
    stance_fraction: float = 0.55
    termination_height_ratio: float = FALL.height_ratio  # of the design's standing base height
    termination_gravity_z: float = FALL.gravity_z  # projected gravity z above this = fallen
    only_positive_rewards: bool = True
    # Reward weights; a term with weight 0 is not computed. Multiplied by the control dt.
    weights: dict[str, float] = field(default_factory=dict)
    terminations: tuple[str, ...] = DEFAULT_TERMINATIONS  # TERMINATION_TERMS, any of them = a fall
    # The teacher's privileged group starts with the base velocity (the estimator's target).
    privileged: tuple[str, ...] = DEFAULT_PRIVILEGED  # PRIVILEGED_TERMS, in order
    critic: tuple[str, ...] = DEFAULT_CRITIC  # CRITIC_TERMS, in order
    events: tuple[str, ...] = DEFAULT_EVENTS  # EVENT_TERMS

    def __post_init__(self) -> None:
        for kind, names, table in (("reward", self.weights, REWARD_TERMS),
                                   ("termination", self.terminations, TERMINATION_TERMS),
                                   ("privileged observation", self.privileged, PRIVILEGED_TERMS),
                                   ("critic observation", self.critic, CRITIC_TERMS),
                                   ("event", self.events, EVENT_TERMS)):
            unknown = set(names) - set(table)
            if unknown:
                raise ValueError(f"task {self.name}: unknown {kind} terms {sorted(unknown)}; known: {sorted(table)}")
        if self.privileged[:1] != ("base_lin_vel",):
            raise ValueError(f"task {self.name}: the privileged group must start with base_lin_vel "
                             f"(the velocity estimator's target), got {self.privileged}")


@dataclass
class RewardInputs:
    """What the reward terms read: all (N, ...) numpy arrays (float64), or all torch tensors
    on one device (float32); a term gives its result in the same kind (wow_orin_policy.arrays)."""

    command: Array
    lin_vel_body: Array
    ang_vel_body: Array
    gravity: Array
    base_height: Array
    target_height: Array
    joint_pos: Array
    joint_vel: Array
    joint_torque: Array
    joint_power: Array
    action: Array
    last_action: Array
    lower: Array
    upper: Array
    foot_z: Array  # (N, 2)
    foot_force: Array  # (N, 2)
    foot_speed_xy: Array  # (N, 2)
    stance: Array  # (N, 2) bool, gait clock says this foot should be on the ground
    terminated: Array  # (N,) bool
    hip_idx: Array  # indices of hip roll/yaw joints
    sigma: float
    swing_height: float


def _track_lin(r: RewardInputs) -> Array:
    xp = namespace(r.command)
    err = xp.sum((r.command[:, :2] - r.lin_vel_body[:, :2]) ** 2, axis=1)
    return xp.exp(-err / r.sigma)


def _track_ang(r: RewardInputs) -> Array:
    return namespace(r.command).exp(-((r.command[:, 2] - r.ang_vel_body[:, 2]) ** 2) / r.sigma)


# max_velocity's forward-speed reward is clipped here, the same for every robot, only against
# numerical blow-ups: 8 m/s is Froude 6.5 for Cassie's 1.0 m leg and 9.7 for Wow Orin's 0.67 m,
# two to three times the Froude number (about 3) at which running animals top out, and past
# what the A1's and the comparison robots' joint speed limits allow. A clip a robot can reach
# censors its top speed (at 3 m/s, two of the three did). serl compare draws it.
FORWARD_SPEED_CLIP_MPS = (-1.0, 8.0)


def _forward(r: RewardInputs) -> Array:
    return namespace(r.lin_vel_body).clip(r.lin_vel_body[:, 0], *FORWARD_SPEED_CLIP_MPS)


def _lateral(r: RewardInputs) -> Array:
    return r.lin_vel_body[:, 1] ** 2


def _contact(r: RewardInputs) -> Array:
    xp = namespace(r.foot_force)
    in_contact = r.foot_force > 1.0
    return xp.astype(xp.sum(in_contact == r.stance, axis=1), xp.real)


def _swing(r: RewardInputs) -> Array:
    swing = ~r.stance & (r.foot_force <= 1.0)
    return namespace(r.foot_z).sum(((r.foot_z - r.swing_height) ** 2) * swing, axis=1)


def _limits(r: RewardInputs) -> Array:
    xp = namespace(r.joint_pos)
    margin = 0.05 * (r.upper - r.lower)
    out = xp.clip(r.lower + margin - r.joint_pos, 0, None) + xp.clip(r.joint_pos - (r.upper - margin), 0, None)
    return xp.sum(out, axis=1)


def _sum_sq(x: Array) -> Array:
    """Row sums of squares."""
    return namespace(x).sum(x**2, axis=1)


def _sum_abs(x: Array) -> Array:
    xp = namespace(x)
    return xp.sum(xp.abs(x), axis=1)


def _as_real(x: Array) -> Array:
    """A bool array as the path's floats (0.0 / 1.0)."""
    xp = namespace(x)
    return xp.astype(x, xp.real)


REWARD_TERMS = {
    "tracking_lin_vel": _track_lin,
    "tracking_ang_vel": _track_ang,
    "forward_velocity": _forward,
    "lateral_velocity": _lateral,
    "lin_vel_z": lambda r: r.lin_vel_body[:, 2] ** 2,
    "ang_vel_xy": lambda r: _sum_sq(r.ang_vel_body[:, :2]),
    "orientation": lambda r: _sum_sq(r.gravity[:, :2]),
    "base_height": lambda r: (r.base_height - r.target_height) ** 2,
    "torques": lambda r: _sum_sq(r.joint_torque),
    "energy": lambda r: _sum_abs(r.joint_power),
    "dof_vel": lambda r: _sum_sq(r.joint_vel),
    "action_rate": lambda r: _sum_sq(r.action - r.last_action),
    "dof_pos_limits": _limits,
    "hip_pos": lambda r: _sum_sq(r.joint_pos[:, r.hip_idx]),
    "contact": _contact,
    "feet_swing_height": _swing,
    "feet_slip": lambda r: namespace(r.foot_force).sum(r.foot_speed_xy**2 * (r.foot_force > 1.0), axis=1),
    "alive": lambda r: namespace(r.base_height).ones_like(r.base_height),
    "termination": lambda r: _as_real(r.terminated),
}


def compute_rewards(weights: dict[str, float], inputs: RewardInputs, dt: float) -> dict[str, Array]:
    """Each weighted term (already × weight × dt), keyed by term name."""
    return {k: REWARD_TERMS[k](inputs) * (w * dt) for k, w in weights.items() if w != 0.0}
